#include "solver/parameter_pieces.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <map>
#include <set>

#include "costs/row_support.h"
#include "costs/skinned_error_function.h"

namespace tc {
namespace {

/// Which columns of each of its blocks can move `term` (all, for a prior).
std::vector<std::vector<char>> columns_used(const SkinnedPoints& model, const SolverTerm& term) {
  if (const auto* skinned = dynamic_cast<const SkinnedErrorFunction*>(term.cost.get())) {
    return skinned->columns_moving();
  }
  std::vector<std::vector<char>> used;
  for (int b : term.blocks) used.emplace_back(model.blocks()[b].size, 1);
  return used;
}

/// Per block: the columns where a piece must end (the block's ends and every edge of a cut).
std::vector<std::set<int>> hard_edges(const SkinnedPoints& model, const std::vector<BlockRange>& cuts) {
  const std::vector<ParameterBlock>& blocks = model.blocks();
  std::vector<std::set<int>> hard(blocks.size());
  for (std::size_t b = 0; b < blocks.size(); ++b) hard[b] = {0, blocks[b].size};
  for (const BlockRange& r : cuts) {
    const auto range = resolve_range(model, r);
    const std::size_t b = static_cast<std::size_t>(&find_block(model, r.block) - blocks.data());
    hard[b].insert(range.first);
    hard[b].insert(range.second);
  }
  return hard;
}

/// Per column of the parameter vector: the terms that depend on it.
std::vector<std::vector<int>> column_users(const SkinnedPoints& model, const std::vector<SolverTerm>& terms) {
  const std::vector<ParameterBlock>& blocks = model.blocks();
  std::vector<std::vector<int>> users(model.num_params());
  for (std::size_t t = 0; t < terms.size(); ++t) {
    const std::vector<std::vector<char>> used = columns_used(model, terms[t]);
    for (std::size_t i = 0; i < terms[t].blocks.size(); ++i) {
      const ParameterBlock& blk = blocks[terms[t].blocks[i]];
      for (int c = 0; c < blk.size; ++c) {
        if (used[i][c]) users[blk.offset + c].push_back(static_cast<int>(t));
      }
    }
  }
  return users;
}

/// Runs of columns that the same terms use, cut at the hard edges: the pieces, and who uses each.
std::vector<Piece> cut_runs(const SkinnedPoints& model, const std::vector<std::set<int>>& hard,
                            const std::vector<std::vector<int>>& users, std::vector<std::vector<int>>* piece_users) {
  const std::vector<ParameterBlock>& blocks = model.blocks();
  std::vector<Piece> pieces;
  for (std::size_t b = 0; b < blocks.size(); ++b) {
    std::set<int> all = hard[b];
    for (int c = 1; c < blocks[b].size; ++c) all.insert(c);
    int begin = 0;
    for (int c : all) {
      if (c == 0) continue;
      std::vector<int> who;  // terms that use any column of [begin, c)
      for (int k = begin; k < c; ++k) who.insert(who.end(), users[blocks[b].offset + k].begin(), users[blocks[b].offset + k].end());
      std::sort(who.begin(), who.end());
      who.erase(std::unique(who.begin(), who.end()), who.end());
      const bool joins = !pieces.empty() && pieces.back().block == static_cast<int>(b) && !hard[b].count(begin) &&
                         piece_users->back() == who;
      if (joins) {
        pieces.back().size += c - begin;
      } else {
        pieces.push_back(Piece{static_cast<int>(b), begin, c - begin});
        piece_users->push_back(who);
      }
      begin = c;
    }
  }
  return pieces;
}

/// Each term over the pieces it uses, in its own block order.
void show_pieces(const std::vector<Piece>& pieces, const std::vector<std::vector<int>>& piece_users,
                 std::vector<SolverTerm>* terms) {
  std::vector<std::vector<std::vector<BlockPiece>>> shown(terms->size());
  std::vector<std::vector<std::vector<int>>> shown_ids(terms->size());
  for (std::size_t t = 0; t < terms->size(); ++t) {
    shown[t].resize((*terms)[t].blocks.size());
    shown_ids[t].resize((*terms)[t].blocks.size());
  }
  for (std::size_t id = 0; id < pieces.size(); ++id) {
    for (int t : piece_users[id]) {
      const SolverTerm& term = (*terms)[t];
      for (std::size_t i = 0; i < term.blocks.size(); ++i) {
        if (term.blocks[i] != pieces[id].block) continue;
        shown[t][i].push_back(BlockPiece{pieces[id].begin, pieces[id].size});
        shown_ids[t][i].push_back(static_cast<int>(id));
      }
    }
  }
  for (std::size_t t = 0; t < terms->size(); ++t) {
    SolverTerm& term = (*terms)[t];
    term.pieces.clear();
    for (const std::vector<int>& ids : shown_ids[t]) term.pieces.insert(term.pieces.end(), ids.begin(), ids.end());
    if (term.pieces.empty()) continue;
    term.ceres_cost = std::make_unique<SubBlockCost>(term.cost.get(), std::move(shown[t]));
  }
}

/// A prior over one block whose pieces may be split by rows.
bool splittable_prior(const SolverTerm& term) {
  const bool prior = dynamic_cast<const SkinnedErrorFunction*>(term.cost.get()) == nullptr && term.blocks.size() == 1;
  return prior && term.pieces.size() >= 2 && term.rows.empty();
}

/// dep[row][q]: row reads a component of the term's q-th piece, as the prior's RowSupport says.
std::vector<std::vector<char>> rows_by_support(const RowSupport& support, const ParameterBlock& blk,
                                               const std::vector<Piece>& pieces, const SolverTerm& term, int rows) {
  const std::size_t np = term.pieces.size();
  std::vector<std::vector<char>> dep(rows, std::vector<char>(np, 0));
  std::vector<int> piece_of(blk.size, -1);  // block component -> index into term.pieces
  for (std::size_t q = 0; q < np; ++q) {
    const Piece& p = pieces[term.pieces[q]];
    for (int c = p.begin; c < p.begin + p.size; ++c) piece_of[c] = static_cast<int>(q);
  }
  std::vector<int> components;
  for (int row = 0; row < rows; ++row) {
    components.clear();
    support.row_components(row, &components);
    for (int c : components) {
      if (c >= 0 && c < blk.size && piece_of[c] >= 0) dep[row][piece_of[c]] = 1;
    }
  }
  return dep;
}

/// The same from the Jacobian's non-zeros at a generic point and two points with every
/// component far from 0 (+-30..50 rad), so that soft-limit rows (zero inside their bounds) show theirs.
std::vector<std::vector<char>> rows_by_probes(const ParameterBlock& blk, const std::vector<Piece>& pieces,
                                              const SolverTerm& term, int rows) {
  const std::size_t np = term.pieces.size();
  std::vector<std::vector<char>> dep(rows, std::vector<char>(np, 0));
  std::vector<double> x(blk.size), r(rows), jac(static_cast<std::size_t>(rows) * blk.size);
  for (int probe = 0; probe < 3; ++probe) {
    for (int k = 0; k < blk.size; ++k) {
      const double s = std::sin(1.7 * k + 0.5);
      x[k] = probe == 0 ? 0.3 * s : (probe == 1 ? 1.0 : -1.0) * (40.0 + 10.0 * s);
    }
    const double* params[] = {x.data()};
    double* jacobians[] = {jac.data()};
    if (!term.cost->Evaluate(params, r.data(), jacobians)) continue;
    for (int row = 0; row < rows; ++row) {
      for (std::size_t q = 0; q < np; ++q) {
        const Piece& p = pieces[term.pieces[q]];
        for (int c = p.begin; c < p.begin + p.size; ++c) {
          if (jac[static_cast<std::size_t>(row) * blk.size + c] != 0.0) dep[row][q] = 1;
        }
      }
    }
  }
  return dep;
}

/// One term per group of rows with the same pieces (a row that shows none keeps every piece);
/// the groups share one evaluation of the prior (SubBlockCost's row group id).
void split_by_groups(SolverTerm* term, const std::vector<Piece>& pieces, std::vector<std::vector<char>> dep,
                     std::vector<SolverTerm>* out) {
  const std::size_t np = term->pieces.size();
  std::map<std::vector<char>, std::vector<int>> groups;
  for (int row = 0; row < static_cast<int>(dep.size()); ++row) {
    if (std::find(dep[row].begin(), dep[row].end(), 1) == dep[row].end()) dep[row].assign(np, 1);
    groups[dep[row]].push_back(row);
  }
  if (groups.size() < 2) {
    out->push_back(std::move(*term));
    return;
  }
  const std::uint64_t group_id = SubBlockCost::next_row_group_id();
  for (auto& g : groups) {
    SolverTerm part{term->name, term->cost, term->blocks, g.second, nullptr, {}};
    std::vector<std::vector<BlockPiece>> shown(1);
    for (std::size_t q = 0; q < np; ++q) {
      if (!g.first[q]) continue;
      part.pieces.push_back(term->pieces[q]);
      shown[0].push_back(BlockPiece{pieces[term->pieces[q]].begin, pieces[term->pieces[q]].size});
    }
    part.ceres_cost = std::make_unique<SubBlockCost>(term->cost.get(), std::move(shown), g.second, group_id);
    out->push_back(std::move(part));
  }
}

}  // namespace

std::vector<Piece> make_pieces(const SkinnedPoints& model, const std::vector<BlockRange>& cuts,
                               std::vector<SolverTerm>* terms) {
  const std::vector<std::set<int>> hard = hard_edges(model, cuts);
  const std::vector<std::vector<int>> users = column_users(model, *terms);
  std::vector<std::vector<int>> piece_users;
  std::vector<Piece> pieces = cut_runs(model, hard, users, &piece_users);
  show_pieces(pieces, piece_users, terms);
  return pieces;
}

void split_prior_rows(const SkinnedPoints& model, const std::vector<Piece>& pieces, std::vector<SolverTerm>* terms) {
  std::vector<SolverTerm> out;
  for (SolverTerm& term : *terms) {
    if (!splittable_prior(term)) {
      out.push_back(std::move(term));
      continue;
    }
    const ParameterBlock& blk = model.blocks()[term.blocks[0]];
    const int rows = term.cost->num_residuals();
    const auto* support = dynamic_cast<const RowSupport*>(term.cost.get());
    split_by_groups(&term, pieces,
                    support != nullptr ? rows_by_support(*support, blk, pieces, term, rows)
                                       : rows_by_probes(blk, pieces, term, rows),
                    &out);
  }
  *terms = std::move(out);
}

}  // namespace tc
