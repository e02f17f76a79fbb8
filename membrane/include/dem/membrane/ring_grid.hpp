// Index arithmetic of the membrane's row-major ring array: index = row * cols + col, columns wrap.
#pragma once
#include <cstddef>

namespace dem::membrane {

/// Rows x cols ring array (docs/model.md §4.11). Odd rows are offset by half a pitch (hexagonal).
struct RingGrid {
  std::size_t rows = 0, cols = 0;
  std::size_t index(std::size_t row, std::ptrdiff_t col) const noexcept {
    const auto c = static_cast<std::ptrdiff_t>(cols);
    return row * cols + static_cast<std::size_t>(((col % c) + c) % c);
  }
  std::size_t size() const noexcept { return rows * cols; }
  /// Checkpoint fields (core/archive.hpp).
  template <class V> void fields(V& v) { v("rows", rows), v("cols", cols); }
  /// The two hexagonal neighbours of (row, col) in row `row + 1` (for row + 1 < rows).
  void up_neighbours(std::size_t row, std::size_t col, std::size_t& a, std::size_t& b) const noexcept {
    const auto c = static_cast<std::ptrdiff_t>(col);
    // Odd rows sit half a pitch to the +azimuth side of even rows.
    if (row % 2 == 0) a = index(row + 1, c - 1), b = index(row + 1, c);
    else a = index(row + 1, c), b = index(row + 1, c + 1);
  }
  /// The two hexagonal neighbours of (row, col) in row `row - 1` (for row >= 1): the balls whose
  /// up_neighbours include it.
  void down_neighbours(std::size_t row, std::size_t col, std::size_t& a, std::size_t& b) const noexcept {
    const auto c = static_cast<std::ptrdiff_t>(col);
    if ((row - 1) % 2 == 0) a = index(row - 1, c), b = index(row - 1, c + 1);
    else a = index(row - 1, c - 1), b = index(row - 1, c);
  }
};

}  // namespace dem::membrane
