// The C++ side of tests/python/test_corrector.py: imucal::ImuCorrector applied to raw
// samples read from a file of native doubles (N x 3, row-major), the results written the
// same way. Usage: python-corrector-reference CAL.json SENSOR IN.bin OUT.bin [TEMP_C]
// (with TEMP_C, the temperature overload with zero specific force).

#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include <imucal/corrector.hpp>

int main(int argc, char** argv) {
  if (argc != 5 && argc != 6) {
    std::fprintf(stderr, "usage: %s CAL.json SENSOR IN.bin OUT.bin [TEMP_C]\n", argv[0]);
    return 2;
  }
  auto corr = imucal::ImuCorrector::load(argv[1]);
  auto slot = imucal::ImuCorrector::slot(argv[2]);
  if (!corr || !slot) {
    std::fprintf(stderr, "%s\n", (!corr ? corr.error() : slot.error()).what().c_str());
    return 1;
  }
  std::ifstream in(argv[3], std::ios::binary);
  const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  std::vector<double> raw(bytes.size() / sizeof(double));
  std::copy(bytes.data(), bytes.data() + raw.size() * sizeof(double), reinterpret_cast<char*>(raw.data()));
  std::vector<double> out(raw.size());
  const bool with_temperature = argc == 6;
  const double temperature_c = with_temperature ? std::strtod(argv[5], nullptr) : 0.0;
  for (std::size_t i = 0; i + 2 < raw.size(); i += 3) {
    const Eigen::Vector3d r(raw[i], raw[i + 1], raw[i + 2]);
    const Eigen::Vector3d v = with_temperature ? corr->apply(*slot, r, temperature_c) : corr->apply(*slot, r);
    out[i] = v[0], out[i + 1] = v[1], out[i + 2] = v[2];
  }
  std::ofstream o(argv[4], std::ios::binary);
  o.write(reinterpret_cast<const char*>(out.data()), static_cast<std::streamsize>(out.size() * sizeof(double)));
  return o ? 0 : 1;
}
