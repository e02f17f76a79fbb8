// The object that tests/CMakeLists.txt builds catch.hpp's precompiled header with (dem_test_pch).
#include <catch2/catch.hpp>
