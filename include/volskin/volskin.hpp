#pragma once
/// \file
/// volskin's installed API in one header (find_package(volskin), target volskin::frame): load a
/// glTF character, pose or take posed frames, and get each frame's volume-corrected positions,
/// without CGAL or OpenMesh. Start with FrameCorrector (volskin/frame/frame_corrector.hpp).
#include "volskin/core/rig/asset.hpp"
#include "volskin/core/rig/character.hpp"
#include "volskin/core/corrector/contact.hpp"
#include "volskin/frame/correction_model.hpp"
#include "volskin/core/corrector/corrector.hpp"
#include "volskin/core/error.hpp"
#include "volskin/frame/frame_corrector.hpp"
#include "volskin/core/geometry.hpp"
#include "volskin/io/gltf.hpp"
#include "volskin/io/pc2.hpp"
#include "volskin/core/rig/pose.hpp"
#include "volskin/core/corrector/region_settings.hpp"
#include "volskin/core/rig/segmentation.hpp"
#include "volskin/core/rig/skinning.hpp"
#include "volskin/core/mesh/topology.hpp"
#include "volskin/core/mesh/volume.hpp"
