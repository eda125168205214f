rosbag2_bagfile_information:
  compression_format: ''
  compression_mode: ''
  custom_data:
    circlat.info: '{"dataset": "runs/scenes_bag", "camera": "rendered RGB-D, overhead",
      "seed": 7, "split": "train", "rate_hz": 5.0, "reference_topic": "/circlat/reference/image_raw",
      "current_topic": "/circlat/current/image_raw", "depth_topics": ["/circlat/reference/image_raw/depth",
      "/circlat/current/image_raw/depth"], "truth_topic": "/circlat/truth/relative_yaw",
      "yaw_convention": "rep103: the truth quaternion turns about +z of the image''s
      optical frame (right-hand, as the node publishes); the records'' yaw is the
      image convention (counter-clockwise on the display, the direction of increasing
      pose index)"}'
    circlat.pairs: '[{"stamp_ns":1700000000000000000,"object":"random_urdfs/896/896.urdf","scene":"00000","family":"photo","yaw":-0.7574619999999999},{"stamp_ns":1700000000200000000,"object":"random_urdfs/111/111.urdf","scene":"00001","family":"photo","yaw":-1.978732},{"stamp_ns":1700000000400000000,"object":"random_urdfs/200/200.urdf","scene":"00002","family":"structured","yaw":0.8123519999999997},{"stamp_ns":1700000000600000000,"object":"random_urdfs/890/890.urdf","scene":"00003","family":"pybullet","yaw":2.776954},{"stamp_ns":1700000000800000000,"object":"random_urdfs/376/376.urdf","scene":"00004","family":"pybullet","yaw":-2.327956},{"stamp_ns":1700000001000000000,"object":"random_urdfs/486/486.urdf","scene":"00005","family":"pybullet","yaw":1.0453489999999999},{"stamp_ns":1700000001200000000,"object":"jenga/jenga.urdf","scene":"00006","family":"photo","yaw":2.5585240000000002},{"stamp_ns":1700000001400000000,"object":"random_urdfs/392/392.urdf","scene":"00007","family":"procedural","yaw":1.0857489999999999},{"stamp_ns":1700000001600000000,"object":"jenga/jenga.urdf","scene":"00008","family":"photo","yaw":-2.954541},{"stamp_ns":1700000001800000000,"object":"random_urdfs/967/967.urdf","scene":"00009","family":"photo","yaw":-0.8489230000000001},{"stamp_ns":1700000002000000000,"object":"random_urdfs/717/717.urdf","scene":"00010","family":"photo","yaw":-0.007566000000000184},{"stamp_ns":1700000002200000000,"object":"random_urdfs/491/491.urdf","scene":"00011","family":"photo","yaw":2.2124830000000006},{"stamp_ns":1700000002400000000,"object":"random_urdfs/612/612.urdf","scene":"00012","family":"photo","yaw":-1.666481},{"stamp_ns":1700000002600000000,"object":"objects/mug.urdf","scene":"00013","family":"procedural","yaw":1.8654989999999998},{"stamp_ns":1700000002800000000,"object":"random_urdfs/732/732.urdf","scene":"00014","family":"pybullet","yaw":-0.21260199999999996},{"stamp_ns":1700000003000000000,"object":"random_urdfs/227/227.urdf","scene":"00015","family":"photo","yaw":2.392112},{"stamp_ns":1700000003200000000,"object":"random_urdfs/067/067.urdf","scene":"00016","family":"pybullet","yaw":0.0438130000000001},{"stamp_ns":1700000003400000000,"object":"random_urdfs/041/041.urdf","scene":"00017","family":"procedural","yaw":-2.402806},{"stamp_ns":1700000003600000000,"object":"random_urdfs/322/322.urdf","scene":"00018","family":"pybullet","yaw":2.898466},{"stamp_ns":1700000003800000000,"object":"random_urdfs/536/536.urdf","scene":"00019","family":"structured","yaw":-0.915384},{"stamp_ns":1700000004000000000,"object":"random_urdfs/917/917.urdf","scene":"00020","family":"photo","yaw":-0.47959700000000005},{"stamp_ns":1700000004200000000,"object":"random_urdfs/407/407.urdf","scene":"00021","family":"pybullet","yaw":-0.25685400000000014},{"stamp_ns":1700000004400000000,"object":"random_urdfs/691/691.urdf","scene":"00022","family":"structured","yaw":-1.663868},{"stamp_ns":1700000004600000000,"object":"random_urdfs/896/896.urdf","scene":"00023","family":"procedural","yaw":-0.757733},{"stamp_ns":1700000004800000000,"object":"random_urdfs/037/037.urdf","scene":"00024","family":"procedural","yaw":1.7091729999999998},{"stamp_ns":1700000005000000000,"object":"random_urdfs/752/752.urdf","scene":"00025","family":"procedural","yaw":0.9026509999999996},{"stamp_ns":1700000005200000000,"object":"jenga/jenga.urdf","scene":"00026","family":"photo","yaw":2.4332139999999995},{"stamp_ns":1700000005400000000,"object":"random_urdfs/551/551.urdf","scene":"00027","family":"structured","yaw":2.772913},{"stamp_ns":1700000005600000000,"object":"jenga/jenga.urdf","scene":"00028","family":"procedural","yaw":-1.711888},{"stamp_ns":1700000005800000000,"object":"random_urdfs/722/722.urdf","scene":"00029","family":"photo","yaw":1.9262259999999998},{"stamp_ns":1700000006000000000,"object":"random_urdfs/090/090.urdf","scene":"00030","family":"structured","yaw":-1.210896},{"stamp_ns":1700000006200000000,"object":"random_urdfs/880/880.urdf","scene":"00031","family":"procedural","yaw":-2.211078},{"stamp_ns":1700000006400000000,"object":"random_urdfs/986/986.urdf","scene":"00032","family":"structured","yaw":-1.890416},{"stamp_ns":1700000006600000000,"object":"cube_small.urdf","scene":"00033","family":"photo","yaw":-0.973805},{"stamp_ns":1700000006800000000,"object":"random_urdfs/326/326.urdf","scene":"00034","family":"photo","yaw":3.112939},{"stamp_ns":1700000007000000000,"object":"random_urdfs/082/082.urdf","scene":"00035","family":"structured","yaw":0.6262099999999999},{"stamp_ns":1700000007200000000,"object":"random_urdfs/055/055.urdf","scene":"00036","family":"procedural","yaw":0.993144},{"stamp_ns":1700000007400000000,"object":"random_urdfs/482/482.urdf","scene":"00037","family":"pybullet","yaw":-0.9316260000000001},{"stamp_ns":1700000007600000000,"object":"random_urdfs/902/902.urdf","scene":"00038","family":"structured","yaw":0.9060280000000001},{"stamp_ns":1700000007800000000,"object":"random_urdfs/002/002.urdf","scene":"00039","family":"structured","yaw":-0.1555979999999999}]'
  duration:
    nanoseconds: 7800000000
  files:
  - duration:
      nanoseconds: 7800000000
    message_count: 200
    path: scenes_rgbd.mcap
    starting_time:
      nanoseconds_since_epoch: 1700000000000000000
  message_count: 200
  relative_file_paths:
  - scenes_rgbd.mcap
  ros_distro: jazzy
  starting_time:
    nanoseconds_since_epoch: 1700000000000000000
  storage_identifier: mcap
  topics_with_message_count:
  - message_count: 40
    topic_metadata:
      name: /circlat/reference/image_raw
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 0
          sec: 0
        depth: 10
        durability: volatile
        history: keep_last
        lifespan:
          nsec: 0
          sec: 0
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 0
          sec: 0
        reliability: reliable
      serialization_format: cdr
      type: sensor_msgs/msg/Image
      type_description_hash: RIHS01_d31d41a9a4c4bc8eae9be757b0beed306564f7526c88ea6a4588fb9582527d47
  - message_count: 40
    topic_metadata:
      name: /circlat/reference/image_raw/depth
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 0
          sec: 0
        depth: 10
        durability: volatile
        history: keep_last
        lifespan:
          nsec: 0
          sec: 0
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 0
          sec: 0
        reliability: reliable
      serialization_format: cdr
      type: sensor_msgs/msg/Image
      type_description_hash: RIHS01_d31d41a9a4c4bc8eae9be757b0beed306564f7526c88ea6a4588fb9582527d47
  - message_count: 40
    topic_metadata:
      name: /circlat/current/image_raw
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 0
          sec: 0
        depth: 10
        durability: volatile
        history: keep_last
        lifespan:
          nsec: 0
          sec: 0
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 0
          sec: 0
        reliability: reliable
      serialization_format: cdr
      type: sensor_msgs/msg/Image
      type_description_hash: RIHS01_d31d41a9a4c4bc8eae9be757b0beed306564f7526c88ea6a4588fb9582527d47
  - message_count: 40
    topic_metadata:
      name: /circlat/current/image_raw/depth
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 0
          sec: 0
        depth: 10
        durability: volatile
        history: keep_last
        lifespan:
          nsec: 0
          sec: 0
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 0
          sec: 0
        reliability: reliable
      serialization_format: cdr
      type: sensor_msgs/msg/Image
      type_description_hash: RIHS01_d31d41a9a4c4bc8eae9be757b0beed306564f7526c88ea6a4588fb9582527d47
  - message_count: 40
    topic_metadata:
      name: /circlat/truth/relative_yaw
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 0
          sec: 0
        depth: 10
        durability: volatile
        history: keep_last
        lifespan:
          nsec: 0
          sec: 0
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 0
          sec: 0
        reliability: reliable
      serialization_format: cdr
      type: geometry_msgs/msg/QuaternionStamped
      type_description_hash: RIHS01_381add86c6c3160644d228ca342182c7fd6c7fab11c7a85ad817a9cc22dbac6e
  version: 9
