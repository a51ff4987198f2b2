// The C++ side of tests/python/test_corrector.py: imucal::ImuCorrector applied to raw
// samples read from a file of native doubles (N x 3, row-major), the results written the
// same way. Usage: python-corrector-reference CAL.json SENSOR IN.bin OUT.bin [TEMP.bin [FORCE.bin]]
// (with TEMP.bin, N temperatures in degC, the overload with the temperature and the
// specific force, N x 3 m/s^2 from FORCE.bin or zero).

#include <cstdio>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include <imucal/corrector.hpp>

namespace {

std::vector<double> read_doubles(const char* path) {
  std::ifstream in(path, std::ios::binary);
  const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  std::vector<double> v(bytes.size() / sizeof(double));
  std::copy(bytes.data(), bytes.data() + v.size() * sizeof(double), reinterpret_cast<char*>(v.data()));
  return v;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 5 || argc > 7) {
    std::fprintf(stderr, "usage: %s CAL.json SENSOR IN.bin OUT.bin [TEMP.bin [FORCE.bin]]\n", argv[0]);
    return 2;
  }
  auto corr = imucal::ImuCorrector::load(argv[1]);
  auto slot = imucal::ImuCorrector::slot(argv[2]);
  if (!corr || !slot) {
    std::fprintf(stderr, "%s\n", (!corr ? corr.error() : slot.error()).what().c_str());
    return 1;
  }
  const std::vector<double> raw = read_doubles(argv[3]);
  const std::vector<double> temperature_c = argc >= 6 ? read_doubles(argv[5]) : std::vector<double>{};
  const std::vector<double> force = argc == 7 ? read_doubles(argv[6]) : std::vector<double>(raw.size(), 0.0);
  if ((argc >= 6 && temperature_c.size() * 3 != raw.size()) || force.size() != raw.size()) {
    std::fprintf(stderr, "TEMP.bin needs N values and FORCE.bin N x 3 for the N x 3 of IN.bin\n");
    return 2;
  }
  std::vector<double> out(raw.size());
  for (std::size_t i = 0; i + 2 < raw.size(); i += 3) {
    const Eigen::Vector3d r(raw[i], raw[i + 1], raw[i + 2]);
    const Eigen::Vector3d f(force[i], force[i + 1], force[i + 2]);
    const Eigen::Vector3d v = argc >= 6 ? corr->apply(*slot, r, temperature_c[i / 3], f) : corr->apply(*slot, r);
    out[i] = v[0], out[i + 1] = v[1], out[i + 2] = v[2];
  }
  std::ofstream o(argv[4], std::ios::binary);
  o.write(reinterpret_cast<const char*>(out.data()), static_cast<std::streamsize>(out.size() * sizeof(double)));
  return o ? 0 : 1;
}
