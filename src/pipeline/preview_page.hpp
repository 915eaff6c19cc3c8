#pragma once
// The preview page's own files (preview/index.html and preview/app.js of the source tree),
// embedded into the library at build time by preview/embed.cmake.
#include <string_view>

namespace volskin::detail {

extern const std::string_view preview_index_html;
extern const std::string_view preview_app_js;

} // namespace volskin::detail
