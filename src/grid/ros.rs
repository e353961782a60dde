//! ROS map_server files (`map.yaml` + PGM/PNG image): load and save belief grids.
// PLACEHOLDER: being written (helper). API: load_map(&Path) -> Result<BeliefGrid, RosMapError>,
// save_map(&BeliefGrid, &Path) -> Result<(), RosMapError>.
