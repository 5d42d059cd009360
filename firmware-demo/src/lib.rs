//! On-robot CAN control loop (filled by the bus issue).
