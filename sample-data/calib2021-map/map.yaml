# calib2021 flat (Kolakowski 2021, CC BY 4.0): SLAM grid registered against
# layout.csv by scripts/calib2021_register_map.py (see registration.json).
image: map.pgm
mode: trinary
resolution: 0.041847
origin: [-10.0369, -4.0522, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
