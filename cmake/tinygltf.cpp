// tinygltf's implementation compiled from Debian's header (VOLSKIN_TINYGLTF_FROM_HEADER=ON), so
// that sanitizer builds and the fuzzers instrument the parser. It has no image decoder or encoder
// (volskin never needs pixels and always sets its own image callbacks); the default callbacks
// that tinygltf's constructor names exist, and refuse.
#define TINYGLTF_IMPLEMENTATION
#define TINYGLTF_NO_STB_IMAGE
#define TINYGLTF_NO_STB_IMAGE_WRITE
#include <tiny_gltf.h>

namespace tinygltf {

bool LoadImageData(Image*, const int, std::string* err, std::string*, int, int, const unsigned char*, int, void*) {
  if (err) *err += "volskin's tinygltf has no image decoder\n";
  return false;
}

bool WriteImageData(const std::string*, const std::string*, const Image*, bool, std::string*, void*) { return false; }

} // namespace tinygltf
