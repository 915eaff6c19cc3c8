#include "volskin/asset.hpp"
