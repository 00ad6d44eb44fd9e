"""Centroidal locomotion pattern generation (Carpentier & Mansard, T-RO 2018).

ROS-free core: contact sequences, centroidal dynamics, the centroidal wrench
cone approximation and the multiple-shooting optimal control problem. The ROS
nodes live in :mod:`centroidal_lpg.nodes` and are thin adapters over it.
"""
