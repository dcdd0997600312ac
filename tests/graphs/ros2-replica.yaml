# The geometric pipeline on a ROS 2 camera recording (written by tests/recording/write_recordings.py
# from the bundled Replica frames). Set the file with --input.
name: ros2-replica
nodes:
  - id: frames
    operator: frame_source/mcap
    params:
      path: recording.mcap
      color_topic: /camera/color/compressed
      depth_topic: /camera/depth/image_raw
      camera_info_topic: /camera/camera_info
      pose_topic: /tf
      world_frame: world
      camera_frame: camera_optical
      depth_scale: 6553.5
      time_tolerance_ms: 20
  - id: masks
    operator: mask_generator/geometric
    inputs:
      frames: frames/frames
  - id: segments
    operator: back_projector/dbscan
    inputs:
      masks: masks/masks
  - id: merge
    operator: merger/iov
    inputs:
      segments: segments/segments
  - id: write
    operator: map_writer/files
    inputs:
      map: merge/map
