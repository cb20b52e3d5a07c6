#pragma once
// Training curves as SVG: one panel per quantity against environment steps.

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>
#include <string>
#include <vector>

namespace nav_example {

/// One line of a panel.
struct Series {
    std::string label;
    std::string colour;
    std::vector<double> x, y;
};

/// One panel: a title and its lines.
struct Panel {
    std::string title;
    std::vector<Series> series;
};

namespace detail {
inline std::string number_label(double v) {
    char buf[32];
    const double a = std::abs(v);
    if (a >= 1e6) std::snprintf(buf, sizeof buf, "%.1fM", v / 1e6);
    else if (a >= 1e4) std::snprintf(buf, sizeof buf, "%.0fk", v / 1e3);
    else if (a >= 100 || v == std::floor(v)) std::snprintf(buf, sizeof buf, "%.0f", v);
    else std::snprintf(buf, sizeof buf, "%.2f", v);
    return buf;
}
}  // namespace detail

/// Panels stacked vertically, sharing the x axis (steps).
inline std::string plot_panels(const std::vector<Panel>& panels, const std::string& heading) {
    const double w = 760, ph = 200, left = 70, right = 20, top = 40, gap = 50;
    const double h = top + panels.size() * (ph + gap);
    std::ostringstream s;
    s << "<svg xmlns='http://www.w3.org/2000/svg' width='" << w << "' height='" << h
      << "' font-family='sans-serif' font-size='12'>\n<rect width='100%' height='100%' "
         "fill='white'/>\n<text x='"
      << w / 2 << "' y='22' text-anchor='middle' font-size='15'>" << heading << "</text>\n";
    double x_max = 1;
    for (const auto& p : panels)
        for (const auto& sr : p.series)
            for (double x : sr.x) x_max = std::max(x_max, x);
    for (std::size_t k = 0; k < panels.size(); ++k) {
        const Panel& p = panels[k];
        const double y0 = top + k * (ph + gap);
        double lo = 1e300, hi = -1e300;
        for (const auto& sr : p.series)
            for (double y : sr.y)
                if (std::isfinite(y)) {
                    lo = std::min(lo, y);
                    hi = std::max(hi, y);
                }
        if (lo > hi) lo = 0, hi = 1;
        if (hi - lo < 1e-9) hi = lo + 1;
        const double pw = w - left - right;
        auto px = [&](double x) { return left + pw * x / x_max; };
        auto py = [&](double y) { return y0 + ph - ph * (y - lo) / (hi - lo); };
        s << "<rect x='" << left << "' y='" << y0 << "' width='" << pw << "' height='" << ph
          << "' fill='none' stroke='#888'/>\n";
        s << "<text x='" << left << "' y='" << y0 - 6 << "' font-size='13'>" << p.title
          << "</text>\n";
        for (int t = 0; t <= 4; ++t) {
            const double yv = lo + (hi - lo) * t / 4, xv = x_max * t / 4;
            s << "<text x='" << left - 6 << "' y='" << py(yv) + 4 << "' text-anchor='end'>"
              << detail::number_label(yv) << "</text>\n";
            s << "<line x1='" << left << "' x2='" << left + pw << "' y1='" << py(yv) << "' y2='"
              << py(yv) << "' stroke='#eee'/>\n";
            s << "<text x='" << px(xv) << "' y='" << y0 + ph + 16 << "' text-anchor='middle'>"
              << detail::number_label(xv) << "</text>\n";
        }
        double legend_x = left + 10;
        for (const auto& sr : p.series) {
            s << "<polyline fill='none' stroke='" << sr.colour << "' stroke-width='1.5' points='";
            for (std::size_t i = 0; i < sr.x.size(); ++i)
                if (std::isfinite(sr.y[i])) s << px(sr.x[i]) << ',' << py(sr.y[i]) << ' ';
            s << "'/>\n<text x='" << legend_x << "' y='" << y0 + 16 << "' fill='" << sr.colour
              << "'>" << sr.label << "</text>\n";
            legend_x += 12 + 7 * sr.label.size();
        }
    }
    s << "<text x='" << w / 2 << "' y='" << h - 8 << "' text-anchor='middle'>environment steps"
      << "</text>\n</svg>\n";
    return s.str();
}

}  // namespace nav_example
