# Figure 5: no fault.
name: normal
description: Healthy plant, square-wave reference on roll and pitch.
figure: 5
duration: 30.0
dt: 0.001
plant: paper
faults: []
