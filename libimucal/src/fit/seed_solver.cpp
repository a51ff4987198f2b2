// The seed models' sub-problem: with the reference linearised at the current τ and
// tilt, the cost is the normal equations' quadratic in the affine parameters x,
//   f(x) = ½·(x − x*)ᵀ·N·(x − x*) + const,   x* its unconstrained (affine) minimum,
// and the seed models restrict x to x(θ). NLopt's L-BFGS minimises f(x(θ)) with the
// analytic gradient Jᵀ·N·(x − x*), in variables scaled by the curvature so that all
// are of order one. The only file that includes NLopt.

#include <cmath>
#include <nlopt.hpp>

#include "engine.hpp"
#include "seed_model.hpp"

namespace imucal::detail {

namespace {

struct Objective {
  const Engine* engine;
  const Eigen::MatrixXd* N;
  const Eigen::VectorXd* xs;
  Eigen::VectorXd theta0, scale;
  std::function<void(const Eigen::VectorXd&, Eigen::VectorXd&, Eigen::MatrixXd*)> to_x;
  Eigen::VectorXd x, theta, gx;
  Eigen::MatrixXd J;

  double eval(const std::vector<double>& u, std::vector<double>& grad) {
    theta = theta0 + scale.cwiseProduct(Eigen::Map<const Eigen::VectorXd>(u.data(), static_cast<Eigen::Index>(u.size())));
    to_x(theta, x, grad.empty() ? nullptr : &J);
    const Eigen::VectorXd dx = x - *xs;
    gx.noalias() = (*N) * dx;
    if (!grad.empty()) {
      const Eigen::VectorXd g = (J.transpose() * gx).cwiseProduct(scale);
      for (Eigen::Index i = 0; i < g.size(); ++i) grad[static_cast<std::size_t>(i)] = g[i];
    }
    return 0.5 * dx.dot(gx);
  }
  static double trampoline(const std::vector<double>& u, std::vector<double>& grad, void* self) {
    return static_cast<Objective*>(self)->eval(u, grad);
  }
};

}  // namespace

Eigen::VectorXd Engine::solve_seed(const NormalEquations& ne, const Eigen::VectorXd& xs, const State& st,
                                   const Eigen::VectorXd* previous, Eigen::VectorXd& theta, bool multi_start) const {
  const Layout& ly = layout_;
  const Eigen::MatrixXd& N = ne.matrix();
  // Starting points: the polar split of the affine solution; the previous iterate;
  // on the first iteration also the orientation perturbed by ±0.3 rad about each
  // axis (the seed's fminunc needed several starts; Euler angles are not convex).
  std::vector<Eigen::VectorXd> starts;
  Eigen::VectorXd polar;
  x_to_theta_start(xs, polar);
  starts.push_back(polar);
  if (previous) starts.push_back(*previous);
  if (multi_start)
    for (int axis = 0; axis < 3; ++axis)
      for (double sgn : {-1.0, 1.0}) {
        Eigen::VectorXd s = polar;
        for (const Block& b : ly.blocks)
          if (b.model != FitModel::affine) s[b.t0 + axis] += sgn * 0.3;
        starts.push_back(s);
      }

  Objective obj;
  obj.engine = this;
  obj.N = &N;
  obj.xs = &xs;
  obj.to_x = [this](const Eigen::VectorXd& t, Eigen::VectorXd& x, Eigen::MatrixXd* J) { theta_to_x(t, x, J); };

  double best_f = std::numeric_limits<double>::infinity();
  Eigen::VectorXd best = polar;
  for (const auto& start : starts) {
    obj.theta0 = start;
    // Curvature scaling: θ_j = θ0_j + u_j / √(JᵀNJ)_jj.
    Eigen::VectorXd x0;
    Eigen::MatrixXd J0;
    theta_to_x(start, x0, &J0);
    const Eigen::MatrixXd A = J0.transpose() * N * J0;
    obj.scale.resize(ly.T);
    for (int j = 0; j < ly.T; ++j) obj.scale[j] = A(j, j) > 0 ? 1.0 / std::sqrt(A(j, j)) : 1.0;
    nlopt::opt opt(nlopt::LD_LBFGS, static_cast<unsigned>(ly.T));
    std::vector<double> lo(ly.T, -HUGE_VAL), hi(ly.T, HUGE_VAL);
    const double bound = options_.time_offset_bound_s;
    for (std::size_t L = 0; L < ly.tau.size(); ++L)
      if (ly.tau[L] >= 0) {
        const int j = ly.tail_t0 + (ly.tau[L] - ly.tail_x0);
        lo[j] = (-bound - st.tau[L] - start[j]) / obj.scale[j];
        hi[j] = (bound - st.tau[L] - start[j]) / obj.scale[j];
      }
    opt.set_lower_bounds(lo);
    opt.set_upper_bounds(hi);
    opt.set_min_objective(&Objective::trampoline, &obj);
    // f is in residual units² and grows by ≈ σ² per unit of u: stop when a step
    // changes f by < 1e-14 relative or moves u by < 1e-9 (a billionth of a σ).
    opt.set_ftol_rel(1e-14);
    opt.set_xtol_abs(1e-9);
    opt.set_maxeval(4000);
    opt.set_vector_storage(20);
    std::vector<double> u(static_cast<std::size_t>(ly.T), 0.0);
    for (int j = 0; j < ly.T; ++j) u[static_cast<std::size_t>(j)] = std::clamp(0.0, lo[j], hi[j]);
    double f = 0;
    try {
      opt.optimize(u, f);
    } catch (const nlopt::roundoff_limited&) {
      // u holds the best point found; round-off at the optimum is the usual cause.
      std::vector<double> g;
      f = obj.eval(u, g);
    } catch (const std::exception&) {
      continue;  // nlopt::forced_stop, std::bad_alloc, invalid args: try the next start
    }
    if (f < best_f) {
      best_f = f;
      best = start + obj.scale.cwiseProduct(Eigen::Map<const Eigen::VectorXd>(u.data(), ly.T));
    }
  }
  theta = best;
  Eigen::VectorXd x;
  theta_to_x(theta, x, nullptr);
  return x;
}

}  // namespace imucal::detail
