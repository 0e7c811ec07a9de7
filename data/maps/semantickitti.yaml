# SemanticKITTI learning map: raw semantic id (low 16 bits of a .label entry) -> training id.
# Source: the `learning_map` of semantic-kitti-api's semantic-kitti.yaml, identical in the SegContrast and PSA
# loaders (data_utils/data_map.py, utils/data_map.py). This file is compiled into psa_data (data/CMakeLists.txt);
# raw ids missing from learning_map map to ignore_id.
dataset: semantickitti
ignore_id: 0

# Training ids 0..19, in id order.
classes: [unlabeled, car, bicycle, motorcycle, truck, other-vehicle, person, bicyclist, motorcyclist, road,
          parking, sidewalk, other-ground, building, fence, vegetation, trunk, terrain, pole, traffic-sign]

learning_map:
  0: 0      # unlabeled
  1: 0      # outlier
  10: 1     # car
  11: 2     # bicycle
  13: 5     # bus -> other-vehicle
  15: 3     # motorcycle
  16: 5     # on-rails -> other-vehicle
  18: 4     # truck
  20: 5     # other-vehicle
  30: 6     # person
  31: 7     # bicyclist
  32: 8     # motorcyclist
  40: 9     # road
  44: 10    # parking
  48: 11    # sidewalk
  49: 12    # other-ground
  50: 13    # building
  51: 14    # fence
  52: 0     # other-structure -> unlabeled
  60: 9     # lane-marking -> road
  70: 15    # vegetation
  71: 16    # trunk
  72: 17    # terrain
  80: 18    # pole
  81: 19    # traffic-sign
  99: 0     # other-object -> unlabeled
  252: 1    # moving-car
  253: 7    # moving-bicyclist
  254: 6    # moving-person
  255: 8    # moving-motorcyclist
  256: 5    # moving-on-rails
  257: 5    # moving-bus
  258: 4    # moving-truck
  259: 5    # moving-other-vehicle

# Names of the raw ids (semantic-kitti.yaml `labels`).
raw_names:
  0: unlabeled
  1: outlier
  10: car
  11: bicycle
  13: bus
  15: motorcycle
  16: on-rails
  18: truck
  20: other-vehicle
  30: person
  31: bicyclist
  32: motorcyclist
  40: road
  44: parking
  48: sidewalk
  49: other-ground
  50: building
  51: fence
  52: other-structure
  60: lane-marking
  70: vegetation
  71: trunk
  72: terrain
  80: pole
  81: traffic-sign
  99: other-object
  252: moving-car
  253: moving-bicyclist
  254: moving-person
  255: moving-motorcyclist
  256: moving-on-rails
  257: moving-bus
  258: moving-truck
  259: moving-other-vehicle

# Raw ids that count as ground in the strict protocol (../shared/data/real/README.md): road, parking,
# sidewalk, other-ground, lane-marking, terrain.
ground_raw_ids: [40, 44, 48, 49, 60, 72]
