# A map_server map of a building floor, in the map frame of a SLAM run started near its centre:
# 1 m of unknown cells around a 30 x 20 m generated floor (generate_building(1000001000,
# size=(30, 20)): a held-out seed, never drawn for training), 0.05 m cells, written as map_saver does.
image: site_map.png
mode: trinary
resolution: 0.05
origin: [-14.0, -10.5, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
