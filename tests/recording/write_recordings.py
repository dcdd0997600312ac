"""Writes camera recordings of a Replica-layout folder with independent MCAP writers, as other
tools would record the same camera: `ros2` with the official `mcap` + `mcap-ros2-support`
packages (ROS 2 CDR, as `ros2 bag record` stores it), `foxglove` with the Foxglove SDK
(`foxglove-sdk`, protobuf well-known schemas). The recording tests feed these to
`frame_source/mcap` and compare the map with `frame_source/replica`'s on the same frames.
`tum` writes the same frames as a TUM RGB-D folder (rgb.txt, depth.txt, groundtruth.txt with
quaternions, depth in 1/5000 m) stamped at TUM-like epoch times, printed as JSON.

    python write_recordings.py ros2|foxglove|tum REPLICA_DIR OUT.mcap|OUT_DIR [options]

Raw colour (rgb8, bgr8) and png are written from the JPEG pixels as PIL decodes them, or, with
`--pixels-from CORE3D.mcap`, from the decoded colour that a core3d recording of the same
frames holds (the `core3d.Frame` envelopes of `/frames/frames`): JPEG decoders differ by a few levels, and the map
comparison should test the recording's encoding, not two JPEG decoders.

Frame i is stamped 1 s + i * 100 ms (depth); colour 3 ms later. The camera pose goes through a
two-link TF chain world -> base_link (moving) -> camera_optical (static, not the identity), so
the reader must compose the chain to get the recorded pose back.
"""
import argparse
import io
import json
import pathlib

import numpy as np
from PIL import Image

T0_NS = 1_000_000_000
STEP_NS = 100_000_000
COLOR_DELAY_NS = 3_000_000
# base_link -> camera_optical: 10 cm forward, 5 cm up, turned 90 degrees about z.
STATIC = np.array([[0.0, -1.0, 0.0, 0.10], [1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.05], [0, 0, 0, 1.0]])
# Body axes (x forward, y left, z up) of a camera in optical axes (x right, y down, z forward):
# the columns are the body axes written in optical coordinates.
OPTICAL_FROM_BODY = np.array([[0.0, -1.0, 0.0, 0.0], [0.0, 0.0, -1.0, 0.0], [1.0, 0.0, 0.0, 0.0], [0, 0, 0, 1.0]])


def quaternion(matrix):
    """x, y, z, w of a rotation matrix (Shepperd's method, on the nearest rotation)."""
    u, _, vt = np.linalg.svd(matrix[:3, :3])
    r = u @ vt
    trace = np.trace(r)
    if trace > 0:
        s = 2.0 * np.sqrt(trace + 1.0)
        return ((r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s, 0.25 * s)
    i = int(np.argmax(np.diag(r)))
    j, k = (i + 1) % 3, (i + 2) % 3
    s = 2.0 * np.sqrt(1.0 + r[i, i] - r[j, j] - r[k, k])
    q = [0.0, 0.0, 0.0]
    q[i] = 0.25 * s
    q[j] = (r[j, i] + r[i, j]) / s
    q[k] = (r[k, i] + r[i, k]) / s
    return (q[0], q[1], q[2], (r[k, j] - r[j, k]) / s)


def load(root):
    root = pathlib.Path(root)
    cam = json.loads((root / "cam_params.json").read_text())["camera"]
    poses = [np.array([float(v) for v in line.split()]).reshape(4, 4)
             for line in (root / "traj.txt").read_text().splitlines() if line.strip()]
    frames = []
    for i, pose in enumerate(poses):
        color = root / "results" / f"frame{i:06d}.jpg"
        depth = root / "results" / f"depth{i:06d}.png"
        if not color.exists():
            break
        frames.append((i, color.read_bytes(), np.array(Image.open(depth)).astype(np.uint16), pose, None))
    return cam, frames


def depth_bytes(raw, encoding, scale):
    if encoding == "16UC1":
        return raw.astype("<u2").tobytes(), 2
    metres = (raw.astype(np.float64) / scale).astype("<f4")
    return metres.tobytes(), 4


def decoded_pixels(path):
    """The colour of each frame as a core3d recording's frames hold it (the MessagePack envelope
    of docs/messages.md, read with plain msgpack)."""
    import msgpack
    from mcap.reader import make_reader

    images = []
    with open(path, "rb") as f:
        for _, _, message in make_reader(f).iter_messages(topics=["/frames/frames"]):
            envelope = msgpack.unpackb(message.data, raw=False)
            assert envelope["type"] == "core3d.Frame", envelope["type"]
            frame = envelope["body"]
            shape = (frame["height"], frame["width"], 3)
            images.append(np.frombuffer(frame["rgb"], np.uint8).reshape(shape))
    return images


def rgb_of(frame, encoding):
    rgb = frame[4] if frame[4] is not None else np.array(Image.open(io.BytesIO(frame[1])).convert("RGB"))
    if encoding == "png":
        out = io.BytesIO()
        Image.fromarray(rgb).save(out, format="PNG")
        return out.getvalue()
    if encoding == "bgr8":
        rgb = rgb[:, :, ::-1]
    return np.ascontiguousarray(rgb).tobytes()


def write_ros2(args, cam, frames):
    from mcap_ros2.writer import Writer

    time_def = "int32 sec\nuint32 nanosec"
    header_def = "builtin_interfaces/Time stamp\nstring frame_id"
    sep = "=" * 80
    deps = f"{sep}\nMSG: std_msgs/Header\n{header_def}\n{sep}\nMSG: builtin_interfaces/Time\n{time_def}\n"
    image_def = ("std_msgs/Header header\nuint32 height\nuint32 width\nstring encoding\n"
                 "uint8 is_bigendian\nuint32 step\nuint8[] data\n" + deps)
    compressed_def = "std_msgs/Header header\nstring format\nuint8[] data\n" + deps
    info_def = ("std_msgs/Header header\nuint32 height\nuint32 width\nstring distortion_model\n"
                "float64[] d\nfloat64[9] k\nfloat64[9] r\nfloat64[12] p\nuint32 binning_x\n"
                "uint32 binning_y\nsensor_msgs/RegionOfInterest roi\n" + deps +
                f"{sep}\nMSG: sensor_msgs/RegionOfInterest\nuint32 x_offset\nuint32 y_offset\n"
                "uint32 height\nuint32 width\nbool do_rectify\n")
    tf_def = (f"geometry_msgs/TransformStamped[] transforms\n{sep}\nMSG: geometry_msgs/TransformStamped\n"
              f"std_msgs/Header header\nstring child_frame_id\ngeometry_msgs/Transform transform\n{sep}\n"
              f"MSG: geometry_msgs/Transform\ngeometry_msgs/Vector3 translation\ngeometry_msgs/Quaternion rotation\n"
              f"{sep}\nMSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z\n{sep}\n"
              f"MSG: geometry_msgs/Quaternion\nfloat64 x\nfloat64 y\nfloat64 z\nfloat64 w\n" + deps)
    with open(args.out, "wb") as f:
        writer = Writer(f)
        image_schema = writer.register_msgdef("sensor_msgs/msg/Image", image_def)
        compressed_schema = writer.register_msgdef("sensor_msgs/msg/CompressedImage", compressed_def)
        info_schema = writer.register_msgdef("sensor_msgs/msg/CameraInfo", info_def)
        tf_schema = writer.register_msgdef("tf2_msgs/msg/TFMessage", tf_def)
        pose_def = (f"std_msgs/Header header\ngeometry_msgs/Pose pose\n{sep}\nMSG: geometry_msgs/Pose\n"
                    f"geometry_msgs/Point position\ngeometry_msgs/Quaternion orientation\n{sep}\n"
                    f"MSG: geometry_msgs/Point\nfloat64 x\nfloat64 y\nfloat64 z\n{sep}\n"
                    f"MSG: geometry_msgs/Quaternion\nfloat64 x\nfloat64 y\nfloat64 z\nfloat64 w\n" + deps)
        pose_schema = writer.register_msgdef("geometry_msgs/msg/PoseStamped", pose_def)

        def stamp(ns, frame_id):
            return {"stamp": {"sec": ns // 1_000_000_000, "nanosec": ns % 1_000_000_000}, "frame_id": frame_id}

        def transform(ns, parent, child, matrix):
            q = quaternion(matrix)
            return {"header": stamp(ns, parent), "child_frame_id": child, "transform": {
                "translation": {"x": matrix[0, 3], "y": matrix[1, 3], "z": matrix[2, 3]},
                "rotation": {"x": q[0], "y": q[1], "z": q[2], "w": q[3]}}}

        # With --body-axes the camera frame in the TF tree is a body frame on the same camera.
        camera_link = STATIC @ OPTICAL_FROM_BODY if args.body_axes else STATIC
        static = transform(0, "base_link", args.camera_frame, camera_link)
        writer.write_message("/tf_static", tf_schema, {"transforms": [static]}, log_time=T0_NS - 1, publish_time=T0_NS - 1)
        k = [cam["fx"], 0.0, cam["cx"], 0.0, cam["fy"], cam["cy"], 0.0, 0.0, 1.0]
        for frame in frames:
            i, jpeg, raw, pose, _ = frame
            t = T0_NS + i * STEP_NS
            tc = t + COLOR_DELAY_NS
            t_depth = t + args.depth_offset_ms * 1_000_000
            base = pose @ np.linalg.inv(STATIC)
            if i in args.no_pose_for:
                pass
            elif args.pose == "tf":
                # Two samples of the moving link around the depth time.
                for dt in (-5_000_000, 5_000_000):
                    writer.write_message("/tf", tf_schema, {"transforms": [transform(t + dt, "world", "base_link", base)]},
                                         log_time=t + dt, publish_time=t + dt)
            else:
                # The camera's own pose in the world, at the depth time.
                q = quaternion(pose)
                msg = {"header": stamp(t_depth, "world"), "pose": {
                    "position": {"x": pose[0, 3], "y": pose[1, 3], "z": pose[2, 3]},
                    "orientation": {"x": q[0], "y": q[1], "z": q[2], "w": q[3]}}}
                writer.write_message("/camera/pose", pose_schema, msg, log_time=t_depth, publish_time=t_depth)
            if args.color in ("jpeg", "png"):
                data = jpeg if args.color == "jpeg" else rgb_of(frame, "png")
                msg = {"header": stamp(tc, args.camera_frame), "format": args.color, "data": data}
                writer.write_message("/camera/color/compressed", compressed_schema, msg, log_time=tc, publish_time=tc)
            else:
                h, w = raw.shape
                msg = {"header": stamp(tc, args.camera_frame), "height": h, "width": w, "encoding": args.color,
                       "is_bigendian": 0, "step": 3 * w, "data": rgb_of(frame, args.color)}
                writer.write_message("/camera/color/image_raw", image_schema, msg, log_time=tc, publish_time=tc)
            data, bpp = depth_bytes(raw, args.depth_encoding, cam["scale"])
            h, w = raw.shape
            msg = {"header": stamp(t_depth, args.camera_frame), "height": h, "width": w,
                   "encoding": args.depth_encoding, "is_bigendian": 0, "step": bpp * w, "data": data}
            writer.write_message("/camera/depth/image_raw", image_schema, msg, log_time=t_depth, publish_time=t_depth)
            info = {"header": stamp(t_depth, args.camera_frame), "height": h, "width": w,
                    "distortion_model": "plumb_bob", "d": [0.0] * 5, "k": k,
                    "r": [1.0, 0, 0, 0, 1.0, 0, 0, 0, 1.0],
                    "p": [cam["fx"], 0.0, cam["cx"], 0.0, 0.0, cam["fy"], cam["cy"], 0.0, 0.0, 0.0, 1.0, 0.0],
                    "binning_x": 0, "binning_y": 0,
                    "roi": {"x_offset": 0, "y_offset": 0, "height": 0, "width": 0, "do_rectify": False}}
            writer.write_message("/camera/camera_info", info_schema, info, log_time=t_depth, publish_time=t_depth)
        writer.finish()


def write_foxglove(args, cam, frames):
    import foxglove
    from foxglove.channels import (CameraCalibrationChannel, CompressedImageChannel,
                                   FrameTransformChannel, RawImageChannel)
    from foxglove.messages import (CameraCalibration, CompressedImage, FrameTransform, Quaternion,
                                   RawImage, Timestamp, Vector3)

    def ts(ns):
        return Timestamp(ns // 1_000_000_000, ns % 1_000_000_000)

    def transform(ns, parent, child, matrix):
        q = quaternion(matrix)
        return FrameTransform(timestamp=ts(ns), parent_frame_id=parent, child_frame_id=child,
                              translation=Vector3(x=matrix[0, 3], y=matrix[1, 3], z=matrix[2, 3]),
                              rotation=Quaternion(x=q[0], y=q[1], z=q[2], w=q[3]))

    writer = foxglove.open_mcap(args.out, allow_overwrite=True)
    color = CompressedImageChannel("/camera/color") if args.color == "jpeg" else RawImageChannel("/camera/color")
    depth = RawImageChannel("/camera/depth")
    calibration = CameraCalibrationChannel("/camera/calibration")
    tf = FrameTransformChannel("/tf")
    tf.log(transform(0, "base_link", args.camera_frame, STATIC), log_time=T0_NS - 1)
    for frame in frames:
        i, jpeg, raw, pose, _ = frame
        t = T0_NS + i * STEP_NS
        tc = t + COLOR_DELAY_NS
        h, w = raw.shape
        for dt in (-5_000_000, 5_000_000):
            tf.log(transform(t + dt, "world", "base_link", pose @ np.linalg.inv(STATIC)), log_time=t + dt)
        if args.color == "jpeg":
            color.log(CompressedImage(timestamp=ts(tc), frame_id=args.camera_frame, data=jpeg, format="jpeg"),
                      log_time=tc)
        else:
            color.log(RawImage(timestamp=ts(tc), frame_id=args.camera_frame, width=w, height=h,
                               encoding=args.color, step=3 * w, data=rgb_of(frame, args.color)), log_time=tc)
        data, bpp = depth_bytes(raw, args.depth_encoding, cam["scale"])
        depth.log(RawImage(timestamp=ts(t), frame_id=args.camera_frame, width=w, height=h,
                           encoding=args.depth_encoding, step=bpp * w, data=data), log_time=t)
        calibration.log(CameraCalibration(timestamp=ts(t), frame_id=args.camera_frame, width=w, height=h,
                                          distortion_model="plumb_bob", D=[0.0] * 5,
                                          K=[cam["fx"], 0.0, cam["cx"], 0.0, cam["fy"], cam["cy"], 0.0, 0.0, 1.0],
                                          R=[1.0, 0, 0, 0, 1.0, 0, 0, 0, 1.0],
                                          P=[cam["fx"], 0.0, cam["cx"], 0.0, 0.0, cam["fy"], cam["cy"], 0.0, 0.0, 0.0, 1.0, 0.0]),
                        log_time=t)
    writer.close()


def write_tum(args, cam, frames):
    """A TUM RGB-D folder: colour at epoch-like stamps, depth 4 ms later, ground truth at 100 Hz
    around them; depth rescaled from Replica's units to TUM's 1/5000 m. Prints the colour
    stamps (as written, to the microsecond) as JSON."""
    out = pathlib.Path(args.out)
    (out / "rgb").mkdir(parents=True, exist_ok=True)
    (out / "depth").mkdir(exist_ok=True)
    rgb_lines, depth_lines, truth_lines, stamps = ["# color images"], ["# depth maps"], ["# ground truth"], []
    for i, jpeg, raw, pose, _ in frames:
        t = 1305031102.175304 + i * 0.0331
        stamps.append(f"{t:.6f}")
        (out / "rgb" / f"{t:.6f}.jpg").write_bytes(jpeg)
        metres = raw.astype(np.float64) / cam["scale"]
        Image.fromarray(np.round(metres * 5000.0).astype(np.uint16)).save(out / "depth" / f"{t + 0.004:.6f}.png")
        rgb_lines.append(f"{t:.6f} rgb/{t:.6f}.jpg")
        depth_lines.append(f"{t + 0.004:.6f} depth/{t + 0.004:.6f}.png")
        q = quaternion(pose)
        truth_lines.append(f"{t - 0.003:.4f} {pose[0, 3]:.6f} {pose[1, 3]:.6f} {pose[2, 3]:.6f} "
                           f"{q[0]:.8f} {q[1]:.8f} {q[2]:.8f} {q[3]:.8f}")
    for name, lines in [("rgb.txt", rgb_lines), ("depth.txt", depth_lines), ("groundtruth.txt", truth_lines)]:
        (out / name).write_text("\n".join(lines) + "\n")
    print(json.dumps(stamps))


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("kind", choices=["ros2", "foxglove", "tum"])
    parser.add_argument("replica")
    parser.add_argument("out")
    parser.add_argument("--color", default=None, help="jpeg (the original files, CompressedImage) or a raw encoding: rgb8, bgr8, or any name (to test rejection)")
    parser.add_argument("--depth-encoding", default="16UC1", help="16UC1 (raw Replica units) or 32FC1 (metres)")
    parser.add_argument("--depth-offset-ms", type=int, default=0, help="ros2: shift depth stamps (colour without depth)")
    parser.add_argument("--camera-frame", default="camera_optical")
    parser.add_argument("--pose", choices=["tf", "pose-stamped"], default="tf",
                        help="ros2: the TF chain on /tf, or the camera pose as PoseStamped on /camera/pose")
    parser.add_argument("--body-axes", action="store_true",
                        help="ros2: the camera frame in the TF tree has body axes (x forward, y left, z up)")
    parser.add_argument("--no-pose-for", type=int, action="append", default=[],
                        help="ros2: write no pose for this frame index (repeatable)")
    parser.add_argument("--pixels-from", default=None, help="a core3d recording whose decoded colour to write")
    args = parser.parse_args()
    cam, frames = load(args.replica)
    if args.pixels_from:
        pixels = decoded_pixels(args.pixels_from)
        assert len(pixels) == len(frames), (len(pixels), len(frames))
        frames = [(i, jpeg, raw, pose, rgb) for (i, jpeg, raw, pose, _), rgb in zip(frames, pixels)]
    if args.kind == "tum":
        write_tum(args, cam, frames)
        return
    if args.kind == "ros2":
        args.color = args.color or "jpeg"
        write_ros2(args, cam, frames)
    else:
        args.color = args.color or "jpeg"
        write_foxglove(args, cam, frames)


if __name__ == "__main__":
    main()
