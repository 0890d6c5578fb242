// The anchor of docs/poses.md: ViSP's own moment-based loop on vsrun's quad, from the start poses that
// experiments/large_displacements.py writes (`--visp-poses FILE`), one result row per pose, tab-separated, to
// --out FILE (default stdout; ViSP itself prints each velocity saturation on stdout).
//
// Features: vpFeatureMomentCommon's x_n, y_n (vpFeatureMomentGravityCenterNormalized), a_n
// (vpFeatureMomentAreaNormalized), P_x, P_y (vpFeatureMomentCInvariant::selectPx / selectPy) and α
// (vpFeatureMomentAlpha, over [-π, π] from the reference's third-order moments), of the four corners as a
// DISCRETE vpMomentObject. Free camera: vpSimulatorCamera (velocity in the camera frame, pose moved by the
// SE(3) exponential, its default speed limits 1 m/s, 90°/s), vpServo EYEINHAND_CAMERA with λ = 1.
//
// Not part of vsrun's build or CI (CI machines have no ViSP). Build and run: experiments/visp_anchor/README.md.
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

#include <visp3/core/vpHomogeneousMatrix.h>
#include <visp3/core/vpMath.h>
#include <visp3/core/vpMomentCommon.h>
#include <visp3/core/vpMomentObject.h>
#include <visp3/core/vpPlane.h>
#include <visp3/core/vpPoint.h>
#include <visp3/robot/vpSimulatorCamera.h>
#include <visp3/visual_features/vpFeatureMomentCInvariant.h>
#include <visp3/visual_features/vpFeatureMomentCommon.h>
#include <visp3/vs/vpServo.h>

namespace {

struct Start {
  std::string name;
  vpHomogeneousMatrix cMo;
};

struct Problem {
  std::vector<vpPoint> corners;  // object frame, z = 0
  vpHomogeneousMatrix cdMo;
  std::vector<Start> starts;
};

// The file of large_displacements.py --visp-poses: tab-separated lines
//   corner <X> <Y>            (m, object frame, z = 0), one per corner in order
//   desired <tx> <ty> <tz> <θux> <θuy> <θuz>   (cdMo, m and rad)
//   start <name> <tx> <ty> <tz> <θux> <θuy> <θuz>   (cMo)
Problem read_problem(const std::string &path)
{
  std::ifstream in(path);
  if (!in) {
    throw std::runtime_error("cannot read " + path);
  }
  Problem pb;
  std::string line;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') {
      continue;
    }
    std::vector<std::string> f;
    std::stringstream ss(line);
    std::string cell;
    while (std::getline(ss, cell, '\t')) {
      f.push_back(cell);
    }
    auto pose = [&f](size_t k) {
      return vpHomogeneousMatrix(std::stod(f[k]), std::stod(f[k + 1]), std::stod(f[k + 2]), std::stod(f[k + 3]),
                                 std::stod(f[k + 4]), std::stod(f[k + 5]));
    };
    if (f[0] == "corner" && f.size() == 3) {
      pb.corners.emplace_back(std::stod(f[1]), std::stod(f[2]), 0.0);
    }
    else if (f[0] == "desired" && f.size() == 7) {
      pb.cdMo = pose(1);
    }
    else if (f[0] == "start" && f.size() == 8) {
      pb.starts.push_back({f[1], pose(2)});
    }
    else {
      throw std::runtime_error(path + ": bad line: " + line);
    }
  }
  if (pb.corners.size() < 3 || pb.starts.empty()) {
    throw std::runtime_error(path + ": needs at least 3 corners and one start");
  }
  return pb;
}

// The corners seen from cMo, as a DISCRETE moment object (normalised image coordinates).
void observe(const std::vector<vpPoint> &corners, const vpHomogeneousMatrix &cMo, vpMomentObject &obj)
{
  std::vector<vpPoint> seen = corners;
  for (vpPoint &p : seen) {
    p.track(cMo);
  }
  obj.fromVector(seen);
}

// The object plane z = 0 in the camera frame as 1/Z = A x + B y + C.
void plane_abc(const vpHomogeneousMatrix &cMo, double &A, double &B, double &C)
{
  vpPlane pl(0, 0, 1.0, 0);
  pl.changeFrame(cMo);
  if (std::fabs(pl.getD()) < 1e-12) {
    throw std::runtime_error("the camera centre lies in the object plane");
  }
  A = -pl.getA() / pl.getD();
  B = -pl.getB() / pl.getD();
  C = -pl.getC() / pl.getD();
}

struct Result {
  vpColVector s0, s_star;  // the features at the start and at the desired pose
  double error;  // ||s - s*|| at the end
  double position_m;
  double rotation_deg;
  unsigned int converged_iter;  // first iteration from which ||s - s*|| stayed <= tol (0: never)
};

Result servo(const Problem &pb, const vpHomogeneousMatrix &cMo0, vpServo::vpServoIteractionMatrixType type,
             bool c46, double dt, double wmax, unsigned int iterations, double tol)
{
  const unsigned int order = 6;  // the interaction of a 3rd-order invariant needs moments up to order 5
  vpMomentObject dst(order), src(order);
  dst.setType(vpMomentObject::DISCRETE);
  src.setType(vpMomentObject::DISCRETE);
  observe(pb.corners, pb.cdMo, dst);
  observe(pb.corners, cMo0, src);

  // Both databases are normalised by the desired view: a*, its μ3 and α* (α's half-turn reference), Z*.
  const double Zd = pb.cdMo[2][3];
  vpMomentCommon moments(vpMomentCommon::getSurface(dst), vpMomentCommon::getMu3(dst),
                         vpMomentCommon::getAlpha(dst), Zd);
  vpMomentCommon moments_d(vpMomentCommon::getSurface(dst), vpMomentCommon::getMu3(dst),
                           vpMomentCommon::getAlpha(dst), Zd);
  vpFeatureMomentCommon features(moments), features_d(moments_d);
  double A, B, C;
  moments_d.updateAll(dst);
  plane_abc(pb.cdMo, A, B, C);
  features_d.updateAll(A, B, C);
  moments.updateAll(src);
  plane_abc(cMo0, A, B, C);
  features.updateAll(A, B, C);

  vpServo task;
  task.setServo(vpServo::EYEINHAND_CAMERA);
  task.setInteractionMatrixType(type);
  task.addFeature(features.getFeatureGravityNormalized(), features_d.getFeatureGravityNormalized());
  task.addFeature(features.getFeatureAn(), features_d.getFeatureAn());
  const unsigned int invariants =
      c46 ? (vpFeatureMomentCInvariant::selectC4() | vpFeatureMomentCInvariant::selectC6())
          : (vpFeatureMomentCInvariant::selectPx() | vpFeatureMomentCInvariant::selectPy());
  task.addFeature(features.getFeatureCInvariant(), features_d.getFeatureCInvariant(), invariants);
  task.addFeature(features.getFeatureAlpha(), features_d.getFeatureAlpha());
  task.setLambda(1.0);

  vpSimulatorCamera robot;
  robot.setSamplingTime(dt);
  robot.setMaxRotationVelocity(vpMath::rad(wmax));
  vpHomogeneousMatrix wMc, wMo;
  robot.getPosition(wMc);
  wMo = wMc * cMo0;

  task.computeError();  // fills the task's s and s* at the start
  const vpColVector s0 = task.s, s_star = task.sStar;
  vpHomogeneousMatrix cMo = cMo0;
  unsigned int since = 0;
  double err = 0.0;
  for (unsigned int iter = 1; iter <= iterations; ++iter) {
    robot.getPosition(wMc);
    cMo = wMc.inverse() * wMo;
    observe(pb.corners, cMo, src);
    moments.updateAll(src);
    plane_abc(cMo, A, B, C);
    features.updateAll(A, B, C);
    vpColVector v = task.computeControlLaw();
    err = task.getError().frobeniusNorm();
    if (err <= tol) {
      if (since == 0) {
        since = iter;
      }
    }
    else {
      since = 0;
    }
    robot.setVelocity(vpRobot::CAMERA_FRAME, v);
  }
  robot.getPosition(wMc);
  cMo = wMc.inverse() * wMo;
  const vpHomogeneousMatrix cdMc = pb.cdMo * cMo.inverse();
  const vpThetaUVector tu(cdMc.getRotationMatrix());
  double angle = std::sqrt(tu.sumSquare());
  return {s0, s_star, err, cdMc.getTranslationVector().frobeniusNorm(), vpMath::deg(angle), since};
}

void usage(const char *argv0)
{
  std::cerr << "usage: " << argv0
            << " POSES.tsv [--out FILE] [--features FILE] [--interaction current|mean|desired] [--invariants pxpy|c4c6] [--dt S]"
               " [--duration S] [--wmax DEG_PER_S] [--tol E] [--pose-tol-mm MM] [--pose-tol-deg DEG]\n";
}

}  // namespace

int main(int argc, char **argv)
{
  if (argc < 2) {
    usage(argv[0]);
    return 2;
  }
  std::string interaction = "current", invariants = "pxpy", out_path, features_path;
  double dt = 0.04, duration = 40.0, wmax = 90.0, tol = 1e-3, pose_tol_mm = 5.0, pose_tol_deg = 1.0;
  for (int i = 2; i < argc; ++i) {
    const std::string arg = argv[i];
    if (i + 1 >= argc) {
      usage(argv[0]);
      return 2;
    }
    const std::string val = argv[++i];
    if (arg == "--out") out_path = val;
    else if (arg == "--features") features_path = val;
    else if (arg == "--interaction") interaction = val;
    else if (arg == "--wmax") wmax = std::stod(val);
    else if (arg == "--invariants") invariants = val;
    else if (arg == "--dt") dt = std::stod(val);
    else if (arg == "--duration") duration = std::stod(val);
    else if (arg == "--tol") tol = std::stod(val);
    else if (arg == "--pose-tol-mm") pose_tol_mm = std::stod(val);
    else if (arg == "--pose-tol-deg") pose_tol_deg = std::stod(val);
    else {
      usage(argv[0]);
      return 2;
    }
  }
  vpServo::vpServoIteractionMatrixType type;
  if (interaction == "current") type = vpServo::CURRENT;
  else if (interaction == "mean") type = vpServo::MEAN;
  else if (interaction == "desired") type = vpServo::DESIRED;
  else {
    std::cerr << "--interaction: current, mean or desired, got " << interaction << "\n";
    return 2;
  }
  if (invariants != "pxpy" && invariants != "c4c6") {
    std::cerr << "--invariants: pxpy or c4c6, got " << invariants << "\n";
    return 2;
  }
  try {
    const Problem pb = read_problem(argv[1]);
    std::ofstream file;
    if (!out_path.empty()) {
      file.open(out_path);
      if (!file) {
        throw std::runtime_error("cannot write " + out_path);
      }
    }
    std::ostream &out = out_path.empty() ? std::cout : file;
    std::ofstream features;  // --features: s at each start and s*, for a check against vsrun's values
    if (!features_path.empty()) {
      features.open(features_path);
      if (!features) {
        throw std::runtime_error("cannot write " + features_path);
      }
    }
    const unsigned int iterations = static_cast<unsigned int>(std::lround(duration / dt));
    out << "# ViSP " << VISP_VERSION_MAJOR << "." << VISP_VERSION_MINOR << "." << VISP_VERSION_PATCH
              << ", interaction " << interaction << ", invariants " << invariants << ", lambda 1, dt " << dt
              << " s, " << iterations << " iterations, rotation speed limit " << wmax << " deg/s\n";
    out << "name\tstatus\tfinal_error\tpose_error_mm\tpose_error_deg\tpose_reached\n";
    for (const Start &s : pb.starts) {
      std::string status;
      Result r{};
      try {
        r = servo(pb, s.cMo, type, invariants == "c4c6", dt, wmax, iterations, tol);
        status = r.converged_iter ? "converged" : "timeout";
      }
      catch (const vpException &e) {
        status = "failed";  // e.g. a singular interaction matrix
        r = {vpColVector(6, NAN), vpColVector(6, NAN), NAN, NAN, NAN, 0};
      }
      const bool reached = r.position_m * 1e3 <= pose_tol_mm && r.rotation_deg <= pose_tol_deg;
      out << s.name << '\t' << status << '\t' << std::setprecision(3) << r.error << '\t' << std::fixed
                << std::setprecision(1) << 1e3 * r.position_m << '\t' << r.rotation_deg << '\t'
                << (reached ? "true" : "false") << '\n'
                << std::defaultfloat << std::flush;
      if (features.is_open()) {
        features << s.name << std::setprecision(17);
        for (unsigned int k = 0; k < r.s0.size(); ++k) features << '\t' << r.s0[k];
        for (unsigned int k = 0; k < r.s_star.size(); ++k) features << '\t' << r.s_star[k];
        features << '\n';
      }
    }
  }
  catch (const std::exception &e) {
    std::cerr << "visp_anchor: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
