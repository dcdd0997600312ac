"""A depth-band mask generator in numpy: one mask per `band_m`-metre band of valid depth in
[near_m, far_m), nearest first, bands under `min_area` pixels dropped; the same arithmetic (f32)
as core3d's built-in `mask_generator/depth_bands`, so the maps agree byte for byte
(tests/it/distributed_python.rs).

    python python/examples/depth_bands.py --graph tests/graphs/python-masks.yaml --node masks \
        --connect tcp/127.0.0.1:7447
"""

import numpy as np

from core3d_operator import Mask, MaskSet, main, operator


def depth_bands(depth: np.ndarray, band_m=0.5, near_m=0.0, far_m=10.0, min_area=400):
    """Masks of a (height, width) float32 depth map."""
    depth = np.asarray(depth, dtype=np.float32)
    near, far, band = np.float32(near_m), np.float32(far_m), np.float32(band_m)
    with np.errstate(invalid="ignore"):
        valid = np.isfinite(depth) & (depth > 0) & (depth >= near) & (depth < far)
        index = np.floor((depth - near) / band)
    index = np.where(valid, index, -1).astype(np.int64)
    masks = []
    for value in np.unique(index[valid]):
        pixels = index == value
        if int(pixels.sum()) >= min_area:
            masks.append(Mask.from_array(pixels, score=1.0, level=0))
    return masks


@operator(inputs={"frames": "core3d.Frame"}, outputs={"masks": "core3d.MaskSet"})
def masks(frame, context):
    settings = {k: context.config[k] for k in ("band_m", "near_m", "far_m", "min_area") if k in context.config}
    return MaskSet(frame, depth_bands(frame.depth_m, **settings))


if __name__ == "__main__":
    main(masks, description=__doc__)
