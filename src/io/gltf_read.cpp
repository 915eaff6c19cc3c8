#include "volskin/io/gltf.hpp"
