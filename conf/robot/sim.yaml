# Simulated arm of the env's task behind a simulated servo bus (12-bit STS3215-like encoders).
name: sim
id: sim_arm_0              # robot id: names its calibration file; each id is a different unit
stuck_motors: []           # fault injection: motors whose encoder reading is frozen (e.g. [elbow])
