// The paper's FNN adaptive controller and its PD baseline as a pure C++ core (no FMI types): the
// same equations, options and operation order as the Python controllers (controllers/adaptive.py,
// controllers/pd.py and their kernels in controllers/_kernels.py), so that with IEEE double
// arithmetic, no contraction to FMA (-ffp-contract=off) and the same libm a step gives the same
// bits as the Python step. README.md of this folder states the reading and every choice.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace ctrl {

enum class Kind : std::uint32_t { adaptive = 0, pd = 1 };
enum class Robust : std::uint32_t { boundary = 0, tanh = 1 };
enum class InputSet : std::uint32_t { body = 0, eta = 1 };

/// Number of FNN inputs of an input set: (nu_r_dot, nu_r, nu, phi, theta) = 20, or with
/// (x, y, z, phi, theta, psi wrapped) = 24.
constexpr int kInputsBody = 20;
constexpr int kInputsEta = 24;
constexpr int kMaxInputs = 24;
int n_inputs(InputSet s);
/// The default physical bound x_max of input i of a set (controllers.adaptive.INPUT_SCALES).
double default_input_scale(InputSet s, int i);

/// Most memory the rule storage may take at max_rules [B] (controllers._validate.MAX_RULE_STORAGE_BYTES).
constexpr double kMaxRuleStorageBytes = 1073741824.0;  // 2^30
/// Largest |theta| accepted: cos(theta) >= kCosThetaMin (controllers._kernels.COS_THETA_MIN).
constexpr double kCosThetaMin = 1e-6;

/// Every option of AdaptiveConfig / PDConfig (the defaults are the Python defaults). Zero in
/// M[k] or input_scale[i] means "the default": F_max[k] sqrt(max_rules) and the input set's bound.
struct Options {
    Kind kind = Kind::adaptive;
    double lam[6] = {0.1, 0.1, 0.1, 0.1, 0.1, 0.1};
    double K_d[36] = {};  ///< row-major; the constructor puts the paper's diagonal here
    double gamma_w = 1000.0;
    double sigma = 0.1;
    double k_e = 100.0;
    double k_md = 0.083;
    std::int64_t max_rules = 500;
    double F_max[6] = {3e3, 3e3, 3e3, 2e3, 5e3, 5e3};
    double M[6] = {0, 0, 0, 0, 0, 0};
    double rho = 1500.0;
    double delta = 0.05;
    Robust robust = Robust::boundary;
    InputSet inputs = InputSet::body;
    double input_scale[kMaxInputs] = {};
    std::int64_t initial_capacity = 64;

    Options();
};

/// The option names as the Python configuration spells them (messages and the FMI table use them).
const char* to_string(Kind k);
const char* to_string(Robust r);
const char* to_string(InputSet s);
bool parse(const std::string& text, Kind& out);
bool parse(const std::string& text, Robust& out);
bool parse(const std::string& text, InputSet& out);

/// Checks the options as the Python configuration does; on failure error names the option
/// ("option 'sigma' must be > 0, got -1") and false is returned.
bool validate(const Options& o, std::string& error);

/// Why a step was refused (nothing of the controller changed).
enum class StepStatus { ok, time_not_increasing, nonfinite_input, singular, nonfinite_result };

/// What one step produced (the controller's diagnostics(); PD fills the FNN parts with zeros).
struct StepOutputs {
    double tau[6] = {};
    double tau_pd[6] = {};
    double f_hat[6] = {};
    double alpha[6] = {};
    double s[6] = {};
    double w_norms[6] = {};
    double b_norm = 0.0;
    std::int64_t n_rules = 0;
    std::int64_t rules_added = 0;
    std::int64_t projection_active = 0;
};

/// The controller: options, the rule base and the previous step time. step() is all or nothing.
class Controller {
public:
    /// o must have passed validate().
    explicit Controller(const Options& o);

    /// One step at time t (must increase; the weight law's dt is t - t_prev, 0 on the first step):
    /// tau = f_hat + J^T K_d s + alpha, then the learning step. On anything but ok, nothing changed.
    StepStatus step(double t, const double eta[6], const double nu[6], const double eta_d[6],
                    const double eta_d_dot[6], const double eta_d_ddot[6]);
    /// The outputs of the last successful step (zeros before the first).
    const StepOutputs& outputs() const { return out_; }
    const Options& options() const { return opt_; }

    std::int64_t n_rules() const { return n_; }
    /// Centre (scaled units), inverse squared width and weights of rule j < n_rules().
    const double* centre(std::int64_t j) const { return &C_[static_cast<std::size_t>(j) * kMaxInputs]; }
    double inv_sigma2(std::int64_t j) const { return inv_sig2_[static_cast<std::size_t>(j)]; }
    const double* weights(std::int64_t j) const { return &W_[static_cast<std::size_t>(j) * 6]; }
    bool has_previous_time() const { return has_prev_; }
    double previous_time() const { return t_prev_; }

    /// The whole mutable state as bytes (header, outputs, rules) and back; a restored controller
    /// continues bit for bit. load() checks the bytes against the options and refuses (naming the
    /// check) without changing anything.
    std::vector<unsigned char> save() const;
    std::size_t saved_size() const;
    bool load(const unsigned char* bytes, std::size_t size, std::string& error);

private:
    void grow_storage(std::size_t rules);
    double forward(const double* xbar, std::int64_t n, double* f);
    void tracking_front(const double* eta, const double* nu, const double* eta_d, const double* eta_d_dot,
                        const double* eta_d_ddot, double* scratch) const;

    Options opt_;
    int n_in_;
    double Mk_[6];
    double scale_[kMaxInputs];
    double kmd2_;
    std::int64_t n_ = 0;
    std::size_t capacity_ = 0;
    std::vector<double> C_;        // capacity x kMaxInputs (row stride kMaxInputs)
    std::vector<double> inv_sig2_; // capacity (one width per rule)
    std::vector<double> W_;        // capacity x 6
    std::vector<double> W_next_;   // the weight law writes here, then the two swap (all or nothing)
    std::vector<double> psi_;      // capacity + 1 (scratch)
    bool has_prev_ = false;
    double t_prev_ = 0.0;
    StepOutputs out_;
};

}  // namespace ctrl
