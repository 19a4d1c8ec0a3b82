#pragma once
// Internal: Table 6.1's material pairs with the speeds of the Table 3.13 references assigned to them (the
// synthetic dataset's assignment, synthetic.cpp): the pairs the thesis's band laws were fitted on.
#include <vector>

#include "cor/fitting/table.hpp"

namespace cor::fitting::detail {

std::vector<PairLaw> thesis_table_pairs();

}  // namespace cor::fitting::detail
