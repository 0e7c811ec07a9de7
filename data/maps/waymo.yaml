# Waymo segmentation classes (the 23 the PSA-SSL loader reads): the label .npy files already hold training ids
# 0..22, so the learning map is the identity. Treating 0 (UNDEFINED) as ignore is our choice, as in the other
# maps; the reference script that writes these labels was not found. Compiled into psa_data.
dataset: waymo
ignore_id: 0

classes: [UNDEFINED, CAR, TRUCK, BUS, OTHER_VEHICLE, MOTORCYCLIST, BICYCLIST, PEDESTRIAN, SIGN, TRAFFIC_LIGHT,
          POLE, CONSTRUCTION_CONE, BICYCLE, MOTORCYCLE, BUILDING, VEGETATION, TREE_TRUNK, CURB, ROAD, LANE_MARKER,
          OTHER_GROUND, WALKABLE, SIDEWALK]

learning_map: {0: 0, 1: 1, 2: 2, 3: 3, 4: 4, 5: 5, 6: 6, 7: 7, 8: 8, 9: 9, 10: 10, 11: 11, 12: 12, 13: 13,
               14: 14, 15: 15, 16: 16, 17: 17, 18: 18, 19: 19, 20: 20, 21: 21, 22: 22}

# CURB, ROAD, LANE_MARKER, OTHER_GROUND, WALKABLE, SIDEWALK. Our choice: the reference defines no Waymo ground set.
ground_raw_ids: [17, 18, 19, 20, 21, 22]
