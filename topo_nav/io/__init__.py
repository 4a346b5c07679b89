"""Robot logs in and out: ROS bags (:mod:`topo_nav.io.bag`, through ``rosbags``)."""
