// Part of build_model: instruments, environment and the contact model (src/build/build_contact.cpp).
#pragma once

#include "lapsph/build/build_model.h"

namespace lapsph {

// Builds the instruments and the environment, checks their placement, and fills Model::contact
// (after the elastic precompute, whose neighbour lists give the pressure mask and the surface).
Status build_contact(const SceneDesc& scene, Model& model, RunConfig& config);

}  // namespace lapsph
