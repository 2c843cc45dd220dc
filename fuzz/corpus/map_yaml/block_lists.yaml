image: a.pgm
resolution: 0.1
origin:
  - 1.5
  - 2
  - 0
negate: true
mode: raw
