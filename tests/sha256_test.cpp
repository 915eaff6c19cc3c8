#define BOOST_TEST_MODULE sha256
#include <boost/test/unit_test.hpp>

#include <random>
#include <string>

#include "volskin/pipeline/sha256.hpp"

using namespace volskin;

BOOST_AUTO_TEST_CASE(fips_180_examples) {
  BOOST_TEST(sha256_hex("") == "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
  BOOST_TEST(sha256_hex("abc") == "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  BOOST_TEST(sha256_hex("abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq") ==
             "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1");
  BOOST_TEST(sha256_hex("abcdefghbcdefghicdefghijdefghijkefghijklfghijklmghijklmnhijklmnoijklmnopjklmnopqklmnopqrlmnopqrs"
                        "mnopqrstnopqrstu") == "cf5b16a778af8380036ce59e7b0492370b249b11e8f07a51afac45037afee9d1");
  BOOST_TEST(sha256_hex(std::string(1000000, 'a')) ==
             "cdc76e5c9914fb9281a1c7e284d73e67f1809a48a497200e046d39ccc7112cd0");
}

BOOST_AUTO_TEST_CASE(incremental_updates_equal_one_update_at_every_split) {
  std::mt19937 random(11);
  std::string bytes(300, '\0');
  for (char& c : bytes) c = static_cast<char>(random());
  const std::string whole = sha256_hex(bytes);
  for (std::size_t split = 0; split <= bytes.size(); ++split) {
    Sha256 hash;
    hash.update(std::string_view(bytes).substr(0, split));
    hash.update(std::string_view(bytes).substr(split));
    BOOST_TEST_INFO("split " << split);
    BOOST_TEST(hash.hex() == whole);
  }
}

BOOST_AUTO_TEST_CASE(one_changed_bit_changes_the_digest) {
  std::string bytes(4096, 'x');
  const std::string before = sha256_hex(bytes);
  bytes[2048] ^= 1;
  BOOST_TEST(sha256_hex(bytes) != before);
}
