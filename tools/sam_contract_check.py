#!/usr/bin/env python3
"""Checks an export of tools/export_sam.py against segment-anything in PyTorch on the same
preprocessed tensors: the encoder's embedding, and the decoder's logits, IoU predictions and
stability scores for three points, against SamPredictor.

    python tools/sam_contract_check.py [MODEL_DIR [WEIGHTS]]   (from the repository root;
    defaults /tmp/sam-check/sam-vit-b-random and MODEL_DIR + ".pth", export_sam.py's outputs)
"""
import sys
import numpy as np, torch, onnxruntime as ort
from PIL import Image
from segment_anything import sam_model_registry, SamPredictor
from segment_anything.utils.amg import calculate_stability_score
model_dir = sys.argv[1] if len(sys.argv) > 1 else "/tmp/sam-check/sam-vit-b-random"
weights = sys.argv[2] if len(sys.argv) > 2 else model_dir.rstrip("/") + ".pth"
sam = sam_model_registry["vit_b"](checkpoint=None); sam.load_state_dict(torch.load(weights)); sam.eval()
img = np.array(Image.open("examples/data/replica-office0-4f/results/frame000000.jpg").convert("RGB"))
p = SamPredictor(sam)
with torch.no_grad():
    p.set_image(img)
    emb_t = p.features.numpy()
    enc = ort.InferenceSession(model_dir + "/encoder.onnx")
    x = p.model.preprocess(p.transform.apply_image_torch(torch.as_tensor(img).permute(2,0,1)[None].float())) if False else None
    # the exact tensor the torch path fed the encoder
    inp = p.transform.apply_image(img); t = torch.as_tensor(inp).permute(2,0,1).contiguous()[None].float()
    t = sam.preprocess(t)
    emb_o = enc.run(None, {"images": t.numpy()})[0]
    print("encoder max abs diff", float(np.abs(emb_o - emb_t).max()), "emb scale", float(np.abs(emb_t).max()))
    pts = np.array([[37.5, 21.25], [600, 340], [1162.5, 658.75]])
    dec = ort.InferenceSession(model_dir + "/decoder.onnx")
    tp = p.transform.apply_coords(pts, img.shape[:2])
    coords = np.stack([np.stack([tp[i], [0, 0]]) for i in range(3)]).astype(np.float32)
    labels = np.array([[1, -1]] * 3, np.float32)
    m_o, i_o = dec.run(None, {"image_embeddings": emb_t, "point_coords": coords, "point_labels": labels,
        "mask_input": np.zeros((1,1,256,256),np.float32), "has_mask_input": np.zeros(1,np.float32),
        "orig_im_size": np.array(img.shape[:2], np.float32)})
    m_t, i_t, _ = p.predict_torch(torch.as_tensor(tp[:, None, :]).float(), torch.ones(3, 1), multimask_output=True, return_logits=True)
    print("decoder masks max abs diff", float(np.abs(m_o - m_t.numpy()).max()), "logit scale", float(np.abs(m_t.numpy()).max()))
    print("iou torch", i_t.numpy().round(4).tolist(), "onnx", i_o.round(4).tolist())
    print("stability torch", calculate_stability_score(m_t, 0.0, 1.0).numpy().round(4).tolist())
    print("logit range", float(m_t.min()), float(m_t.max()), "frac>0", float((m_t>0).float().mean()))
