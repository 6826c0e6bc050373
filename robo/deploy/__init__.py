"""`robo deploy`: serve a checkpoint (`server`), drive a robot from it without waiting for the
model (`client`, no torch), and measure both in simulation (`bench`). The wire format is in
`protocol`."""
