// The Boost.Test entry point of a test executable whose source makes none: with precompiled
// headers (VOLSKIN_PCH) Boost.Test's headers come before a test's `#define BOOST_TEST_MODULE`,
// which then defines no main(). The linker takes this object from the support library only where
// the test defines no main() itself (without precompiled headers, each test has its own). The
// master test suite is named as BOOST_TEST_MODULE would: after the executable, less "_test".
#include <boost/test/unit_test.hpp>

#include <filesystem>
#include <string>

namespace {

bool init_master_suite() {
  auto& master = boost::unit_test::framework::master_test_suite();
  std::string name = master.argc > 0 ? std::filesystem::path(master.argv[0]).filename().string() : "volskin";
  if (name.ends_with("_test")) name.resize(name.size() - 5);
  master.p_name.value = name;
  return true;
}

} // namespace

int main(int argc, char* argv[]) { return boost::unit_test::unit_test_main(&init_master_suite, argc, argv); }
