// Gamma and dGamma/dx of a boundary exported with `tandem export MODEL --format svmgrad`,
// read as SVMGrad's svm_grad.cpp reads it (docs/FORMATS.md, section 3), with the size
// checks svm_grad.cpp does not make. Feature vectors come on stdin, D numbers each; each
// line printed is Gamma, then the D components of dGamma/dx.
//   g++ -O2 -o svmgrad_gamma svmgrad_gamma.cpp && ./svmgrad_gamma boundary.txt < x.txt
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <vector>

int main(int argc, char** argv) {
    if (argc != 2) {
        std::cerr << "usage: svmgrad_gamma MODEL.txt < FEATURES\n";
        return 2;
    }
    std::ifstream in(argv[1]);
    int d = 0, n = 0;
    double b = 0, sigma = 0;
    if (!(in >> d >> n >> b >> sigma) || d < 1 || n < 1 || !(sigma > 0)) {
        std::cerr << argv[1] << ": not an SVMGrad model\n";
        return 2;
    }
    std::vector<double> ya(n), sv(static_cast<size_t>(d) * n);  // sv: D x nSV, row-major
    for (auto& v : ya) in >> v;
    for (auto& v : sv) in >> v;
    if (!in) {
        std::cerr << argv[1] << ": the file ends before its D x nSV support vectors\n";
        return 2;
    }
    std::vector<double> x(d), grad(d);
    while (true) {
        for (auto& v : x)
            if (!(std::cin >> v)) return 0;
        double gamma = b;
        std::fill(grad.begin(), grad.end(), 0.0);
        for (int s = 0; s < n; ++s) {
            double r2 = 0;
            for (int k = 0; k < d; ++k) {
                double t = x[k] - sv[static_cast<size_t>(k) * n + s];
                r2 += t * t;
            }
            double w = ya[s] * std::exp(-r2 / (2 * sigma * sigma));
            gamma += w;
            for (int k = 0; k < d; ++k)
                grad[k] -= w * (x[k] - sv[static_cast<size_t>(k) * n + s]) / (sigma * sigma);
        }
        std::printf("%.12e", gamma);
        for (double g : grad) std::printf(" %.12e", g);
        std::printf("\n");
    }
}
