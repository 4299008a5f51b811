// The training data loader (motion/loader.h).
#include "motion/data/loader.h"

#include <algorithm>
#include <cmath>
#include <condition_variable>
#include <cstring>
#include <deque>
#include <exception>
#include <mutex>
#include <random>
#include <thread>

#include "motion/data/dataset.h"
#include "motion/core/error.h"
#include "motion/data/h5pack.h"
#include "motion/io/file.h"
#include "motion/core/mirror.h"
#include "motion/core/skeleton.h"

namespace motion {
namespace {

// Portable draws from mt19937_64's raw output (std:: distributions differ between libraries).
class Draw {
 public:
  explicit Draw(uint64_t seed) : gen_(seed) {}
  uint64_t bits() { return gen_(); }
  // Uniform in [0, n).
  uint64_t below(uint64_t n) {
    const uint64_t limit = UINT64_MAX - UINT64_MAX % n;
    uint64_t x;
    do x = gen_(); while (x >= limit);
    return x % n;
  }
  int64_t between(int64_t lo, int64_t hi) {  // inclusive
    return lo + static_cast<int64_t>(below(static_cast<uint64_t>(hi - lo + 1)));
  }

 private:
  std::mt19937_64 gen_;
};

struct Clip {
  std::string name;
  FloatArray feats;  // [N, D] unnormalized
};

struct Item {
  int clip = 0;
  int64_t begin = 0, end = 0;     // rows of the clip
  std::vector<Caption> captions;  // candidates for this item
};

}  // namespace

void LoaderOptions::validate() const {
  auto bad = [](const std::string& field, int64_t v, const std::string& want) {
    throw Error("loader options: " + field + " = " + std::to_string(v) + ", expected " + want);
  };
  if (source.empty()) throw Error("loader options: source is empty");
  if (batch_size < 1) bad("batch_size", batch_size, ">= 1");
  if (unit < 1) bad("unit", unit, ">= 1");
  if (mode == Mode::kFixed) {
    if (window < 1) bad("window", window, ">= 1");
  } else {
    if (max_frames < unit) bad("max_frames", max_frames, ">= unit (" + std::to_string(unit) + ")");
    if (min_frames < 2 * unit)
      bad("min_frames", min_frames, ">= 2 * unit (" + std::to_string(2 * unit) + ")");
    if (max_clip_frames <= min_frames)
      bad("max_clip_frames", max_clip_frames, "> min_frames (" + std::to_string(min_frames) + ")");
    if ((max_clip_frames - 1) / unit * unit > max_frames)
      bad("max_clip_frames", max_clip_frames,
          "at most max_frames + unit (" + std::to_string(max_frames + unit) + ")");
  }
  if (prefetch < 0 || prefetch > 64) bad("prefetch", prefetch, "0..64");
  if (normalize) {
    if (normalizer.mean.numel() == 0) throw Error("loader options: normalize is set but the normalizer is empty");
    if (normalizer.mean.numel() != normalizer.std.numel())
      throw Error("loader options: normalizer mean has " + std::to_string(normalizer.mean.numel()) +
                  " dims but std has " + std::to_string(normalizer.std.numel()));
  }
}

struct Loader::Impl {
  LoaderOptions opt;
  const Skeleton* skel = nullptr;
  int dim = 0;
  int64_t t_max = 0;
  double fps = 20.0;
  std::vector<Clip> clips;
  std::vector<Item> items;
  int64_t n_skipped = 0;
  std::vector<float> inv_std;

  // Producer state (touched only by the producing side).
  Draw draw;
  std::vector<int64_t> order;
  size_t cursor = 0;
  int64_t epoch_made = -1;

  // Queue shared with the consumer.
  std::mutex mu;
  std::condition_variable cv;
  std::deque<Batch> queue;
  bool stop = false;
  std::exception_ptr error;
  std::thread worker;
  int64_t epoch_returned = 0;

  explicit Impl(LoaderOptions o) : opt(std::move(o)), draw(opt.seed) {}

  // Sets fps, then calls add(id, features, captions) for every clip of the split.
  template <typename Add>
  void for_each_clip(const Add& add) {
    if (file_extension(opt.source) == ".h5") {
      const DatasetPack pack = read_pack(opt.source);
      fps = pack.fps;
      for (int64_t i : pack.split_indices(opt.split)) add(pack.names[i], pack.clip(i), pack.captions[i]);
      return;
    }
    Dataset ds(opt.source);
    fps = ds.fps();
    for (const auto& id : ds.split_ids(opt.split)) {
      FloatArray f;
      try {
        f = ds.features(id);
      } catch (const std::exception& e) {
        rethrow_with_context("loader: clip '" + id + "' of '" + opt.source + "'", e);
      }
      add(id, std::move(f), ds.captions(id));
    }
  }

  void load() {
    for_each_clip([&](const std::string& id, FloatArray f, std::vector<Caption> caps) {
      if (f.ndim() != 2 || f.dim(0) < 1)
        throw Error("loader: clip '" + id + "': expected features [N, D], got " + shape_str(f.shape));
      if (dim == 0) dim = static_cast<int>(f.dim(1));
      if (f.dim(1) != dim)
        throw Error("loader: clip '" + id + "': expected " + std::to_string(dim) +
                    "-dim features (as the first clip), got " + shape_str(f.shape));
      const int64_t n = f.dim(0);
      std::vector<Item> clip_items;
      if (opt.mode == LoaderOptions::Mode::kFixed) {
        if (n >= opt.window) {
          Item it;
          it.begin = 0;
          it.end = n;
          for (const auto& c : caps)
            if (c.start == 0.0 && c.end == 0.0) it.captions.push_back(c);
          if (it.captions.empty()) it.captions = caps;
          clip_items.push_back(std::move(it));
        }
      } else {
        auto keep = [&](int64_t len) { return len >= opt.min_frames && len < opt.max_clip_frames; };
        Item whole;
        whole.begin = 0;
        whole.end = n;
        bool has_whole = caps.empty();
        for (const auto& c : caps) {
          if (c.start == 0.0 && c.end == 0.0) {
            whole.captions.push_back(c);
            has_whole = true;
          } else {
            // A caption of a time span becomes its own item, as the reference loaders.
            const int64_t b = static_cast<int64_t>(c.start * fps), e = std::min<int64_t>(n, static_cast<int64_t>(c.end * fps));
            if (b < e && keep(e - b)) {
              Item seg;
              seg.begin = b;
              seg.end = e;
              seg.captions = {c};
              clip_items.push_back(std::move(seg));
            }
          }
        }
        if (has_whole && keep(n)) clip_items.insert(clip_items.begin(), std::move(whole));
      }
      if (clip_items.empty()) {
        ++n_skipped;
        return;
      }
      const int ci = static_cast<int>(clips.size());
      for (auto& it : clip_items) {
        it.clip = ci;
        items.push_back(std::move(it));
      }
      clips.push_back({id, std::move(f)});
    });
    if (dim > 0) skel = &Skeleton::by_feature_dim(dim);
    if (opt.normalize) {
      if (opt.normalizer.dim() != dim)
        throw Error("loader: the normalizer has " + std::to_string(opt.normalizer.dim()) +
                    " dims but the features of '" + opt.source + "' have " + std::to_string(dim));
      inv_std.resize(dim);
      for (int d = 0; d < dim; ++d) {
        const float s = opt.normalizer.std.data[d];
        if (!(s > 0.0f) || !std::isfinite(s))
          throw Error("loader: normalizer std[" + std::to_string(d) + "] = " + std::to_string(s) +
                      ", expected a finite value > 0");
        inv_std[d] = 1.0f / s;
      }
    }
    if (static_cast<int64_t>(items.size()) < opt.batch_size)
      throw Error("loader: split '" + opt.split + "' of '" + opt.source + "' has " +
                  std::to_string(items.size()) + " items after the length filter, fewer than batch_size " +
                  std::to_string(opt.batch_size));
    t_max = opt.mode == LoaderOptions::Mode::kFixed ? opt.window : opt.max_frames;
  }

  int64_t batches_per_epoch() const { return static_cast<int64_t>(items.size()) / opt.batch_size; }

  void new_epoch() {
    ++epoch_made;
    order.resize(items.size());
    for (size_t i = 0; i < order.size(); ++i) order[i] = static_cast<int64_t>(i);
    for (size_t i = order.size() - 1; i > 0; --i) std::swap(order[i], order[draw.below(i + 1)]);
    cursor = 0;
  }

  Batch make_batch() {
    if (epoch_made < 0 || cursor + opt.batch_size > order.size()) new_epoch();
    const int64_t B = opt.batch_size;
    Batch b;
    b.epoch = epoch_made;
    b.features = FloatArray({B, t_max, dim});  // zero initialised: the padding
    b.lengths.resize(B);
    b.captions.resize(B);
    b.tokens.resize(B);
    b.names.resize(B);
    FloatArray window;
    for (int64_t k = 0; k < B; ++k) {
      const Item& it = items[order[cursor++]];
      const Clip& clip = clips[it.clip];
      const int64_t n = it.end - it.begin;
      // Draw order as the reference's __getitem__: caption, length coin, crop start.
      const Caption* cap = nullptr;
      if (!it.captions.empty()) cap = &it.captions[draw.below(it.captions.size())];
      int64_t len, start;
      if (opt.mode == LoaderOptions::Mode::kFixed) {
        len = opt.window;
      } else {
        const bool shorter = opt.unit < 10 && draw.below(3) == 2;
        len = (n / opt.unit - (shorter ? 1 : 0)) * opt.unit;
        len = std::min<int64_t>(len, opt.max_frames);
      }
      start = it.begin + draw.between(0, n - len);
      const bool mirrored = opt.mirror && (draw.bits() >> 63);
      const float* src = clip.feats.ptr() + start * dim;
      if (mirrored) {
        window = FloatArray({len, dim});
        std::memcpy(window.ptr(), src, sizeof(float) * len * dim);
        window = mirror_features(window, *skel);
        src = window.ptr();
      }
      float* dst = b.features.ptr() + k * t_max * dim;
      if (opt.normalize) {
        const float* mean = opt.normalizer.mean.ptr();
        const float* inv = inv_std.data();
        for (int64_t t = 0; t < len; ++t, src += dim, dst += dim)
          for (int d = 0; d < dim; ++d) dst[d] = (src[d] - mean[d]) * inv[d];
      } else {
        std::memcpy(dst, src, sizeof(float) * len * dim);
      }
      b.lengths[k] = len;
      b.names[k] = (mirrored ? "M" : "") + clip.name;
      if (cap) {
        b.captions[k] = mirrored ? mirror_caption(cap->text) : cap->text;
        b.tokens[k] = cap->tokens;
        if (mirrored)
          for (auto& t : b.tokens[k]) t = mirror_caption(t);
      }
    }
    return b;
  }

  void run() {
    try {
      for (;;) {
        {
          std::unique_lock<std::mutex> lock(mu);
          cv.wait(lock, [&] { return stop || static_cast<int>(queue.size()) < opt.prefetch; });
          if (stop) return;
        }
        Batch b = make_batch();
        {
          std::lock_guard<std::mutex> lock(mu);
          queue.push_back(std::move(b));
        }
        cv.notify_all();
      }
    } catch (...) {
      std::lock_guard<std::mutex> lock(mu);
      error = std::current_exception();
      cv.notify_all();
    }
  }
};

Loader::Loader(LoaderOptions opt) {
  opt.validate();
  impl_ = std::make_unique<Impl>(std::move(opt));
  impl_->load();
  if (impl_->opt.prefetch > 0) impl_->worker = std::thread([this] { impl_->run(); });
}

Loader::~Loader() {
  if (impl_ && impl_->worker.joinable()) {
    {
      std::lock_guard<std::mutex> lock(impl_->mu);
      impl_->stop = true;
    }
    impl_->cv.notify_all();
    impl_->worker.join();
  }
}

Batch Loader::next() {
  Impl& m = *impl_;
  Batch b;
  if (m.opt.prefetch == 0) {
    b = m.make_batch();
  } else {
    std::unique_lock<std::mutex> lock(m.mu);
    m.cv.wait(lock, [&] { return !m.queue.empty() || m.error; });
    if (m.queue.empty() && m.error) std::rethrow_exception(m.error);
    b = std::move(m.queue.front());
    m.queue.pop_front();
    lock.unlock();
    m.cv.notify_all();
  }
  m.epoch_returned = b.epoch;
  return b;
}

int64_t Loader::n_clips() const { return static_cast<int64_t>(impl_->clips.size()); }
int64_t Loader::n_items() const { return static_cast<int64_t>(impl_->items.size()); }
int64_t Loader::n_skipped() const { return impl_->n_skipped; }
int Loader::feature_dim() const { return impl_->dim; }
int64_t Loader::epoch() const { return impl_->epoch_returned; }
int64_t Loader::batches_per_epoch() const { return impl_->batches_per_epoch(); }

}  // namespace motion
