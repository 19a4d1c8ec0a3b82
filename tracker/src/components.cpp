#include "cor/tracker/components.hpp"

#include <algorithm>
#include <numeric>

#include "cor/common/error.hpp"

namespace cor::tracker {
namespace {
// Provisional labels and their equivalences; parents always point to smaller labels, so a root is the
// first-seen label of its component.
class Equivalences {
 public:
  int make() {
    parent_.push_back(static_cast<int>(parent_.size()));
    return parent_.back();
  }
  int root(int a) {
    while (parent_[a] != a) a = parent_[a] = parent_[parent_[a]];
    return a;
  }
  int unite(int a, int b) {
    a = root(a), b = root(b);
    if (a > b) std::swap(a, b);
    parent_[b] = a;
    return a;
  }
  size_t size() const { return parent_.size(); }

 private:
  std::vector<int> parent_{0};  // label 0 is the background
};
}  // namespace

Components label_components(const cv::Mat& binary) {
  if (binary.type() != CV_8U) throw Error("internal: label_components needs a CV_8U image");
  Components out;
  out.labels = cv::Mat::zeros(binary.size(), CV_32S);
  Equivalences eq;
  const int rows = binary.rows, cols = binary.cols;
  // First pass: a provisional label per pixel from its already-seen neighbours (W, NW, N, NE).
  for (int y = 0; y < rows; ++y) {
    const uchar* in = binary.ptr<uchar>(y);
    int* label = out.labels.ptr<int>(y);
    const int* above = y > 0 ? out.labels.ptr<int>(y - 1) : nullptr;
    for (int x = 0; x < cols; ++x) {
      if (!in[x]) continue;
      int l = x > 0 ? label[x - 1] : 0;
      if (above) {
        for (int dx = -1; dx <= 1; ++dx) {
          const int xx = x + dx;
          if (xx < 0 || xx >= cols || !above[xx]) continue;
          l = l ? eq.unite(l, above[xx]) : above[xx];
        }
      }
      label[x] = l ? l : eq.make();
    }
  }
  // Second pass: final labels numbered in order of first appearance, with areas and boxes.
  std::vector<int> final_label(eq.size(), 0);
  for (int y = 0; y < rows; ++y) {
    int* label = out.labels.ptr<int>(y);
    for (int x = 0; x < cols; ++x) {
      if (!label[x]) continue;
      const int root = eq.root(label[x]);
      if (!final_label[root]) {
        out.items.push_back({0, cv::Rect(x, y, 0, 0)});
        final_label[root] = static_cast<int>(out.items.size());
      }
      const int k = final_label[root];
      label[x] = k;
      Component& c = out.items[k - 1];
      ++c.area;
      const int x0 = std::min(c.box.x, x), y0 = std::min(c.box.y, y);
      const int x1 = std::max(c.box.x + c.box.width, x + 1), y1 = std::max(c.box.y + c.box.height, y + 1);
      c.box = cv::Rect(x0, y0, x1 - x0, y1 - y0);
    }
  }
  return out;
}

}  // namespace cor::tracker
