"""ros2_circlat: rotation estimation with bio-inspired circular latent spaces (Plebe & Da Lio).

The model, training, evaluation and dataset code never import ROS; only ``node`` and the
bag player do, so researchers can use the method without a ROS install.
"""
__version__ = "0.1.0"
