rosbag2_bagfile_information:
  compression_format: ''
  compression_mode: ''
  custom_data:
    circlat.info: '{"dataset": "apc-proc-N5", "camera": "N5", "poses": 120, "seed":
      0, "rate_hz": 5.0, "objects": ["synth_004", "synth_005", "synth_008", "synth_009",
      "synth_011", "synth_013", "synth_016", "synth_019", "synth_020", "synth_023",
      "synth_036", "synth_044", "synth_050", "synth_052", "synth_053", "synth_064",
      "synth_065", "synth_066", "synth_074", "synth_075"], "reference_topic": "/circlat/reference/image_raw",
      "current_topic": "/circlat/current/image_raw", "truth_topic": "/circlat/truth/relative_yaw",
      "yaw_convention": "rep103: the truth quaternion turns about +z of the image''s
      optical frame (right-hand, as the node publishes); the records'' yaw is the
      image convention (counter-clockwise on the display, the direction of increasing
      pose index)"}'
    circlat.pairs: '[{"stamp_ns":1700000000000000000,"object":"synth_066","camera":"N5","reference_pose":76,"current_pose":17,"yaw":-3.089232776029963},{"stamp_ns":1700000000200000000,"object":"synth_013","camera":"N5","reference_pose":36,"current_pose":40,"yaw":0.2094395102393194},{"stamp_ns":1700000000400000000,"object":"synth_005","camera":"N5","reference_pose":1,"current_pose":22,"yaw":1.0995574287564276},{"stamp_ns":1700000000600000000,"object":"synth_065","camera":"N5","reference_pose":77,"current_pose":66,"yaw":-0.5759586531581284},{"stamp_ns":1700000000800000000,"object":"synth_036","camera":"N5","reference_pose":72,"current_pose":68,"yaw":-0.20943951023931895},{"stamp_ns":1700000001000000000,"object":"synth_053","camera":"N5","reference_pose":75,"current_pose":20,"yaw":-2.879793265790644},{"stamp_ns":1700000001200000000,"object":"synth_044","camera":"N5","reference_pose":112,"current_pose":25,"yaw":1.7278759594743862},{"stamp_ns":1700000001400000000,"object":"synth_065","camera":"N5","reference_pose":80,"current_pose":80,"yaw":0.0},{"stamp_ns":1700000001600000000,"object":"synth_019","camera":"N5","reference_pose":102,"current_pose":48,"yaw":-2.827433388230814},{"stamp_ns":1700000001800000000,"object":"synth_004","camera":"N5","reference_pose":91,"current_pose":58,"yaw":-1.7278759594743862},{"stamp_ns":1700000002000000000,"object":"synth_065","camera":"N5","reference_pose":21,"current_pose":31,"yaw":0.5235987755982987},{"stamp_ns":1700000002200000000,"object":"synth_066","camera":"N5","reference_pose":2,"current_pose":66,"yaw":-2.932153143350474},{"stamp_ns":1700000002400000000,"object":"synth_005","camera":"N5","reference_pose":35,"current_pose":92,"yaw":2.9845130209103035},{"stamp_ns":1700000002600000000,"object":"synth_020","camera":"N5","reference_pose":48,"current_pose":51,"yaw":0.15707963267948966},{"stamp_ns":1700000002800000000,"object":"synth_004","camera":"N5","reference_pose":14,"current_pose":14,"yaw":0.0},{"stamp_ns":1700000003000000000,"object":"synth_052","camera":"N5","reference_pose":63,"current_pose":20,"yaw":-2.2514747350726854},{"stamp_ns":1700000003200000000,"object":"synth_013","camera":"N5","reference_pose":73,"current_pose":44,"yaw":-1.5184364492350664},{"stamp_ns":1700000003400000000,"object":"synth_019","camera":"N5","reference_pose":55,"current_pose":54,"yaw":-0.05235987755983018},{"stamp_ns":1700000003600000000,"object":"synth_065","camera":"N5","reference_pose":117,"current_pose":42,"yaw":2.356194490192345},{"stamp_ns":1700000003800000000,"object":"synth_052","camera":"N5","reference_pose":114,"current_pose":72,"yaw":-2.199114857512855},{"stamp_ns":1700000004000000000,"object":"synth_065","camera":"N5","reference_pose":82,"current_pose":46,"yaw":-1.8849555921538759},{"stamp_ns":1700000004200000000,"object":"synth_019","camera":"N5","reference_pose":105,"current_pose":1,"yaw":0.837758040957278},{"stamp_ns":1700000004400000000,"object":"synth_044","camera":"N5","reference_pose":86,"current_pose":67,"yaw":-0.9948376736367681},{"stamp_ns":1700000004600000000,"object":"synth_036","camera":"N5","reference_pose":45,"current_pose":82,"yaw":1.937315469713706},{"stamp_ns":1700000004800000000,"object":"synth_020","camera":"N5","reference_pose":58,"current_pose":24,"yaw":-1.7802358370342164},{"stamp_ns":1700000005000000000,"object":"synth_066","camera":"N5","reference_pose":8,"current_pose":0,"yaw":-0.4188790204786379},{"stamp_ns":1700000005200000000,"object":"synth_036","camera":"N5","reference_pose":42,"current_pose":2,"yaw":-2.0943951023931957},{"stamp_ns":1700000005400000000,"object":"synth_044","camera":"N5","reference_pose":30,"current_pose":68,"yaw":1.9896753472735353},{"stamp_ns":1700000005600000000,"object":"synth_053","camera":"N5","reference_pose":71,"current_pose":11,"yaw":-3.141592653589793},{"stamp_ns":1700000005800000000,"object":"synth_016","camera":"N5","reference_pose":91,"current_pose":17,"yaw":2.408554367752174},{"stamp_ns":1700000006000000000,"object":"synth_016","camera":"N5","reference_pose":106,"current_pose":17,"yaw":1.6231562043547267},{"stamp_ns":1700000006200000000,"object":"synth_011","camera":"N5","reference_pose":85,"current_pose":39,"yaw":-2.408554367752174},{"stamp_ns":1700000006400000000,"object":"synth_004","camera":"N5","reference_pose":10,"current_pose":55,"yaw":2.356194490192345},{"stamp_ns":1700000006600000000,"object":"synth_065","camera":"N5","reference_pose":48,"current_pose":22,"yaw":-1.3613568165555776},{"stamp_ns":1700000006800000000,"object":"synth_016","camera":"N5","reference_pose":28,"current_pose":3,"yaw":-1.3089969389957474},{"stamp_ns":1700000007000000000,"object":"synth_066","camera":"N5","reference_pose":9,"current_pose":16,"yaw":0.36651914291880905},{"stamp_ns":1700000007200000000,"object":"synth_052","camera":"N5","reference_pose":40,"current_pose":108,"yaw":-2.7227136331111534},{"stamp_ns":1700000007400000000,"object":"synth_009","camera":"N5","reference_pose":103,"current_pose":37,"yaw":2.827433388230814},{"stamp_ns":1700000007600000000,"object":"synth_066","camera":"N5","reference_pose":95,"current_pose":59,"yaw":-1.8849555921538759},{"stamp_ns":1700000007800000000,"object":"synth_011","camera":"N5","reference_pose":92,"current_pose":98,"yaw":0.3141592653589793},{"stamp_ns":1700000008000000000,"object":"synth_044","camera":"N5","reference_pose":48,"current_pose":47,"yaw":-0.05235987755983018},{"stamp_ns":1700000008200000000,"object":"synth_009","camera":"N5","reference_pose":113,"current_pose":3,"yaw":0.5235987755982987},{"stamp_ns":1700000008400000000,"object":"synth_050","camera":"N5","reference_pose":69,"current_pose":56,"yaw":-0.6806784082777888},{"stamp_ns":1700000008600000000,"object":"synth_013","camera":"N5","reference_pose":108,"current_pose":68,"yaw":-2.0943951023931957},{"stamp_ns":1700000008800000000,"object":"synth_066","camera":"N5","reference_pose":23,"current_pose":113,"yaw":-1.5707963267948966},{"stamp_ns":1700000009000000000,"object":"synth_074","camera":"N5","reference_pose":5,"current_pose":48,"yaw":2.2514747350726854},{"stamp_ns":1700000009200000000,"object":"synth_050","camera":"N5","reference_pose":12,"current_pose":73,"yaw":-3.089232776029963},{"stamp_ns":1700000009400000000,"object":"synth_050","camera":"N5","reference_pose":91,"current_pose":82,"yaw":-0.4712388980384681},{"stamp_ns":1700000009600000000,"object":"synth_020","camera":"N5","reference_pose":52,"current_pose":108,"yaw":2.932153143350474},{"stamp_ns":1700000009800000000,"object":"synth_075","camera":"N5","reference_pose":23,"current_pose":82,"yaw":3.089232776029963},{"stamp_ns":1700000010000000000,"object":"synth_004","camera":"N5","reference_pose":51,"current_pose":44,"yaw":-0.3665191429188095},{"stamp_ns":1700000010200000000,"object":"synth_050","camera":"N5","reference_pose":41,"current_pose":40,"yaw":-0.05235987755983018},{"stamp_ns":1700000010400000000,"object":"synth_050","camera":"N5","reference_pose":113,"current_pose":114,"yaw":0.05235987755982974},{"stamp_ns":1700000010600000000,"object":"synth_023","camera":"N5","reference_pose":100,"current_pose":70,"yaw":-1.5707963267948966},{"stamp_ns":1700000010800000000,"object":"synth_020","camera":"N5","reference_pose":59,"current_pose":109,"yaw":2.617993877991495},{"stamp_ns":1700000011000000000,"object":"synth_036","camera":"N5","reference_pose":27,"current_pose":1,"yaw":-1.3613568165555776},{"stamp_ns":1700000011200000000,"object":"synth_005","camera":"N5","reference_pose":49,"current_pose":82,"yaw":1.7278759594743862},{"stamp_ns":1700000011400000000,"object":"synth_053","camera":"N5","reference_pose":89,"current_pose":54,"yaw":-1.8325957145940457},{"stamp_ns":1700000011600000000,"object":"synth_074","camera":"N5","reference_pose":111,"current_pose":13,"yaw":1.1519173063162569},{"stamp_ns":1700000011800000000,"object":"synth_008","camera":"N5","reference_pose":15,"current_pose":102,"yaw":-1.7278759594743862}]'
  duration:
    nanoseconds: 11800000000
  files:
  - duration:
      nanoseconds: 11800000000
    message_count: 180
    path: synth_n5_pairs.mcap
    starting_time:
      nanoseconds_since_epoch: 1700000000000000000
  message_count: 180
  relative_file_paths:
  - synth_n5_pairs.mcap
  ros_distro: jazzy
  starting_time:
    nanoseconds_since_epoch: 1700000000000000000
  storage_identifier: mcap
  topics_with_message_count:
  - message_count: 60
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
  - message_count: 60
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
  - message_count: 60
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
