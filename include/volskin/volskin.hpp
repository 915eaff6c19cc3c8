#pragma once
/// \file
/// volskin's installed API in one header (find_package(volskin), target volskin::frame): load a
/// glTF character, pose or take posed frames, and get each frame's volume-corrected positions,
/// without CGAL or OpenMesh. Start with FrameCorrector (volskin/frame_corrector.hpp).
#include "volskin/asset.hpp"
#include "volskin/character.hpp"
#include "volskin/contact.hpp"
#include "volskin/correction_model.hpp"
#include "volskin/corrector.hpp"
#include "volskin/error.hpp"
#include "volskin/frame_corrector.hpp"
#include "volskin/geometry.hpp"
#include "volskin/io/gltf.hpp"
#include "volskin/io/pc2.hpp"
#include "volskin/pose.hpp"
#include "volskin/region_settings.hpp"
#include "volskin/segmentation.hpp"
#include "volskin/skinning.hpp"
#include "volskin/topology.hpp"
#include "volskin/volume.hpp"
