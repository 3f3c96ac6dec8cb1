# Planar 3R arm of the lab report: three uniform slender rods, reach 1 m.
name: planar3
gravity: 9.81 m/s^2          # along -y
links:                       # from the base to the tip
  - {length: 1/3 m, mass: 4.5 kg}          # com defaults to length/2, inertia to m l^2/12
  - {length: 1/3 m, mass: 4.0 kg}
  - {length: 1/3 m, mass: 4.2 kg}
