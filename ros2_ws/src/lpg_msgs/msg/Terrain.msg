# The contact surfaces the contact planner may use (topic terrain: reliable,
# transient_local, depth 1). header.frame_id: the world frame ('' = world);
# at most 256 surfaces. A terrain that fails validation is refused with one
# ERROR on lpg/status (what, where, why) and the previous one stays.
std_msgs/Header header
ContactSurface[] surfaces
