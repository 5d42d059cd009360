//! TurtleBot3 world in Rapier 2D (filled by the sim-host issue).
