# Every parameter of circlat_node with its default. Use with
#   ros2 run ros2_circlat circlat_node --ros-args --params-file config/circlat_node.yaml
#   circlat node --ros-args --params-file config/circlat_node.yaml
/**:  # any node name and namespace (a file keyed circlat_node: is ignored after -r __node:=other)
  ros__parameters:
    model_path: ""               # "" = the shipped default (models/circlat_robust.pt); any checkpoint works
    camera_elevation_deg: -1.0   # with model_path "": the shipped model nearest this elevation (10/30/50/70/89); -1 = default
    device: cpu                  # cpu or cuda (falls back to cpu with a warning)
    threads: 0                   # torch CPU threads, 0 = half the logical CPUs (at least 1)
    parallel_pair: true          # the pair's two images encoded on two threads at once (each with `threads`)
    spin_wait_ms: 0.0            # after a pair, poll this long for the next before blocking (a core kept busy)
    runtime: torch               # torch | onnx (ONNX Runtime, CPU; pip install onnxruntime onnx)
    mode: pair                   # pair | reference | library
    reference_topic: reference/image_raw   # relative: /<namespace>/reference/image_raw
    current_topic: current/image_raw
    image_transport: raw         # raw (sensor_msgs/Image) or compressed (<topic>/compressed)
    reliable: false              # false = SensorData QoS (best effort); true = reliable
    qos_depth: 5
    queue_size: 10               # pairing queue per topic
    max_queue_mb: 256            # bound on decoded images waiting to pair, MiB
    max_pending: 1               # pairs waiting for the model: 1 = newest only (live); more for bag replay
    max_pixels: 16777216         # largest image (w x h); compressed: checked before decoding
    jump_tolerance: 1.0          # seconds back in time that reset pairing (looped bag, restarted driver)
    crop: auto                   # auto (what arrives: depth, else mask, else roi, else none) | none | roi (<topic>/roi RegionOfInterest) | mask (<topic>/mask mono8, by stamp) | depth (<topic>/depth 16UC1/32FC1, by stamp) | grabcut (colour only: in the ROI or, without one, seeded by a mask head)
    grabcut_seed: circlat_tabletop.pt  # crop grabcut without an ROI: the checkpoint whose mask head seeds GrabCut; model = model_path's own
    second_opinion: auto         # the model asked where model_path is unsure (confidence < 0.5); auto = circlat_tabletop.pt beside the default; '' = never
    camera_info_topic: ""        # crop depth: CameraInfo placing the object (pose position); '' = beside current_topic
    depth_min_height: 0.01       # crop depth: metres above the supporting plane that count as the object
    peer_check: true             # crop mask/depth/grabcut: confidence times the agreement with polar correlation on the same crops; depth: the peers outvote
    min_level_range: 12          # [runtime] a view whose levels span less than this (of 255) is blank: counted, not estimated
    crop_scale: 2.0              # crop side / the ROI's or mask's longer side
    accuracy: auto               # auto: the accurate path (mask_rotations 4, verify_candidates 6) when it fits the pairs' period | fast | accurate
    slop: 0.0                    # [runtime] seconds; 0 = exact stamp match
    confidence_threshold: 0.97   # [runtime] confidence (P(grasp within 10 deg)) below this: no angle; -1 = every angle
    ambiguity_margin: 0.05       # [runtime] 180-degree ambiguity flag margin
    angle_offset: 0.0            # [runtime] radians added to the yaw
    axis_sign: 1                 # [runtime] +1 / -1
    axis: z                      # axis of the published quaternions
    library_path: ""             # library mode: .npz from `circlat library build`
    object_id: ""                # [runtime] library mode: the object in view
    diagnostics_period: 1.0
    autostart: true              # false: a managed lifecycle node (configure, activate)
