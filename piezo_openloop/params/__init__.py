"""Configuration: ROS 2 parameter files (:mod:`.files`), the parameter schema of every
node (:mod:`.schema`) and where the installed configuration lives (:mod:`.resources`).
No ROS import."""
