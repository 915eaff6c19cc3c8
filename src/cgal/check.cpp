#include "volskin/check.hpp"
