"""ROS 2 adapters over the centroidal_lpg library (the only modules that import rclpy).

contact_sequence_node, lpg_node, ik_node and recorder_node each hold one
node; conversions turns messages into the library's dataclasses and back.
"""
