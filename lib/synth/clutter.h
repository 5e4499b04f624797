// The world of the `clutter` preset, made to fail the way real cluttered desks fail: a desk
// with a printed cloth against a wall with a poster, a monitor and keyboard, a shelf beside it
// full of things, and unknown objects of many kinds among the known ones (cables, a laptop,
// mugs, bowls, boxes, books, bottles, a metal press, primitives and whole objects of other
// sets), some of them shiny.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "core/geometry_types.h"
#include "synth/environments.h"
#include "synth/scene_generator.h"

namespace scenepose {

/// "cluttered_desk": a 1.4 x 0.8 m desk with a printed top, a wall (poster, monitor) behind
/// it at +y and a shelf of unknown things to one side; objects go on the front of the desk.
/// The camera stands in front, 0.6-1.2 m away, looking down 30-70 degrees.
Environment MakeClutteredDesk(uint64_t seed);

/// An unknown object. `shiny` surfaces lose depth in blobs (SensorOptions::specular_dropout).
struct UnknownObject {
  std::string kind;  ///< cable, laptop, mug, bowl, box, books, bottle, press, primitive, other
  Mesh mesh;         ///< metres, centred on its bounding box
  bool shiny = false;
};

/// One unknown object drawn from the kinds above; "other" is a whole object of `others`
/// (objects of other sets, none of them known). Deterministic for a seed.
UnknownObject MakeUnknownObject(const std::vector<const Mesh*>& others, uint64_t seed);

/// The project's procedural objects that can stand in a scene as unknown ones beside
/// `known`: none with a known name and none whose sorted extents are all within `tolerance`
/// (relative) of a known object's (a look-alike would be an unlabelled copy of it).
std::vector<Mesh> UnknownProceduralObjects(const std::vector<SynthObject>& known,
                                           double tolerance = 0.15);

}  // namespace scenepose
