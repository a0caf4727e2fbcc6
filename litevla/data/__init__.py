"""Teleoperation datasets: recording, synchronisation, preprocessing, split and data card.

Algorithm 1 steps 1-4: ``recorder`` (capture), ``sync`` (match by timestamp, label),
``transforms`` (preprocess), ``split`` (85:15 by episode), run together by ``prepare``;
``card`` describes the result, ``bag`` imports rosbag2 recordings and ``lerobot`` exports to
and imports from LeRobotDataset v3.0. Sim, live ROS capture and imports all write one
format. Stamps are int nanoseconds; velocities are m/s and rad/s (REP 103: +x forward, +z yaw
counter-clockwise). Paths inside tables and labels are POSIX paths relative to the dataset
root, except ``file`` in an episode's own index, which is relative to the episode
directory::

    DATASET/
      episodes/episode_000000/
        meta.json         recorder: the caller's meta (source "sim"|"ros"|"rosbag"|"lerobot",
                          instruction, seed, target, ...; an import may fix the episode's
                          split "train"|"val") + format_version, complete=false;
                          at close atomically replaced with complete=true, num_frames,
                          num_commands, duration_s (first to last frame) and close()'s fields
        frames/000000.png RGB, zlib level 1; written as frames/.000000.png.tmp, then renamed
        frames.jsonl      {"index": 0, "file": "frames/000000.png", "stamp_ns": ...} per line,
                          appended and flushed after the PNG is in place
        commands.jsonl    {"stamp_ns": ..., "linear": ..., "angular": ...} per line, flushed
        index.parquet     at close: the frames table (index, file, stamp_ns)
        commands.parquet  at close: the commands table (stamp_ns, linear, angular)
        labels/000000.json  prepare, one per labelled frame: {"image", "timestamp" (s),
                          "stamp_ns", "linear", "angular", "action", "command_stamp_ns"}
        frames_224x224/   prepare, only for frames not at the configured (height, width):
                          resized copies, which ``image`` then points to
      samples.parquet     prepare, one row per labelled frame: episode, frame_index, image
                          (file to train on), source_image (as recorded), stamp_ns,
                          command_stamp_ns, linear, angular, action, verb, speed, duration_s,
                          split ("train"|"val"), instruction, and search (the label is
                          a simulated operator's search turn, never flipped) where any is
      manifest.json       prepare: format_version, config, split {seed, val_fraction, train,
                          val, fixed_by_source (episodes whose meta set the side)},
                          preprocess {frame_shape, mean, std, online}, counts, per-episode
                          sync counts, problems [{file, problem}], samples_sha256 (of the file)
      card.md, card.json  card: classes per split, durations, speeds, environment, limits

A crashed episode keeps ``complete=false`` and lacks the parquet files; prepare then reads
the jsonl logs, skips a torn last line and reports both. Labels use the action grammar of
``litevla.actions``: the nearest command within the tolerance gives verb and speed, and the
duration is how long the operator keeps commanding that class from the command's stamp.

Importing this package loads no torch, mujoco or ROS.
"""
