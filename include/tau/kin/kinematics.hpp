#pragma once
// Umbrella header of tau::kin.
#include "tau/kin/full_model.hpp"
#include "tau/kin/geometry.hpp"
#include "tau/kin/hash.hpp"
#include "tau/kin/nominal.hpp"
#include "tau/kin/params.hpp"
#include "tau/kin/types.hpp"
