name: sim
id: sim_arm_0
stuck_motors: []
