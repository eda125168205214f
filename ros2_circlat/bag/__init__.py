"""rosbag2 tools on ``rosbags``: write MCAP bags of image pairs, read them, inspect any bag,
replay to topics (``play``, the only module here that imports rclpy) and evaluate offline."""
