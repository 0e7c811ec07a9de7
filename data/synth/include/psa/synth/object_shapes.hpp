#pragma once
// Builders for the objects of a street scene, each in its own frame (x forward, y left, z up from the
// ground contact at the origin). Sizes are drawn from distributions close to KITTI's and SemanticKITTI's
// classes; every builder fills name, label and parts and calls update_bounds(), leaving pose, velocity and
// instance to the caller.
#include "psa/synth/random.hpp"
#include "psa/synth/scene.hpp"

namespace psa::synth {

SceneObject make_car(Rng& rng);          // hatchbacks to SUVs: 3.4-5.2 m long
SceneObject make_truck(Rng& rng);        // box trucks and vans with a cab: 5.5-10 m
SceneObject make_bus(Rng& rng);          // 10.5-12.5 m city buses
SceneObject make_pedestrian(Rng& rng);   // adults and some children, standing or mid-stride
SceneObject make_cyclist(Rng& rng);      // rider and bicycle, one instance (SemanticKITTI "bicyclist")
SceneObject make_bicycle(Rng& rng);      // a parked bicycle
SceneObject make_tree(Rng& rng);         // trunk plus a canopy of overlapping noisy volumes
SceneObject make_pole(Rng& rng);         // plain poles and street lights with an arm
SceneObject make_traffic_sign(Rng& rng); // a thin pole (80) carrying a retro-reflective plate (81)
SceneObject make_bush(Rng& rng);         // a low noisy-volume shrub (stuff: no instance)
// Stuff along the street; `length` is the extent along the object's x axis (metres).
SceneObject make_building(Rng& rng, double length, double depth, double height);
SceneObject make_hedge(Rng& rng, double length);
SceneObject make_fence(Rng& rng, double length);
SceneObject make_wall(Rng& rng, double length);

// Gives an object its moving class (252-259) and a velocity along its heading.
void set_moving(SceneObject& object, double speed_mps);

}  // namespace psa::synth
