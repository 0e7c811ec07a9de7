# nuScenes lidarseg learning map: raw class (one uint8 per point in <token>_lidarseg.bin) -> training id.
# Source: the PSA-SSL reference code's utils/data_map.py. Compiled into psa_data; raw ids missing
# from learning_map map to ignore_id.
dataset: nuscenes
ignore_id: 0

# Training ids 0..16, in id order.
classes: [noise, barrier, bicycle, bus, car, construction_vehicle, motorcycle, pedestrian, traffic_cone, trailer,
          truck, driveable_surface, other_flat, sidewalk, terrain, manmade, vegetation]

learning_map:
  0: 0      # noise
  1: 0      # animal
  2: 7      # human.pedestrian.adult
  3: 7      # human.pedestrian.child
  4: 7      # human.pedestrian.construction_worker
  5: 0      # human.pedestrian.personal_mobility
  6: 7      # human.pedestrian.police_officer
  7: 0      # human.pedestrian.stroller
  8: 0      # human.pedestrian.wheelchair
  9: 1      # movable_object.barrier
  10: 0     # movable_object.debris
  11: 0     # movable_object.pushable_pullable
  12: 8     # movable_object.trafficcone
  13: 0     # static_object.bicycle_rack
  14: 2     # vehicle.bicycle
  15: 3     # vehicle.bus.bendy
  16: 3     # vehicle.bus.rigid
  17: 4     # vehicle.car
  18: 5     # vehicle.construction
  19: 0     # vehicle.emergency.ambulance
  20: 0     # vehicle.emergency.police
  21: 6     # vehicle.motorcycle
  22: 9     # vehicle.trailer
  23: 10    # vehicle.truck
  24: 11    # flat.driveable_surface
  25: 12    # flat.other
  26: 13    # flat.sidewalk
  27: 14    # flat.terrain
  28: 15    # static.manmade
  29: 0     # static.other
  30: 16    # static.vegetation
  31: 0     # vehicle.ego

# Names of the raw ids (nuScenes lidarseg category.json, index order).
raw_names:
  0: noise
  1: animal
  2: human.pedestrian.adult
  3: human.pedestrian.child
  4: human.pedestrian.construction_worker
  5: human.pedestrian.personal_mobility
  6: human.pedestrian.police_officer
  7: human.pedestrian.stroller
  8: human.pedestrian.wheelchair
  9: movable_object.barrier
  10: movable_object.debris
  11: movable_object.pushable_pullable
  12: movable_object.trafficcone
  13: static_object.bicycle_rack
  14: vehicle.bicycle
  15: vehicle.bus.bendy
  16: vehicle.bus.rigid
  17: vehicle.car
  18: vehicle.construction
  19: vehicle.emergency.ambulance
  20: vehicle.emergency.police
  21: vehicle.motorcycle
  22: vehicle.trailer
  23: vehicle.truck
  24: flat.driveable_surface
  25: flat.other
  26: flat.sidewalk
  27: flat.terrain
  28: static.manmade
  29: static.other
  30: static.vegetation
  31: vehicle.ego

# The flat.* classes. Our choice: the reference defines no nuScenes ground set.
ground_raw_ids: [24, 25, 26, 27]
