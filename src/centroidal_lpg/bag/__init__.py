"""Bags: writing rosbag2-layout MCAP bags (ROS-free), reading them back,
``python -m centroidal_lpg.bag info|plot|replay|reindex``."""
