#include "apps/html_report.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <vector>

#include "env/core/atomic_file.h"

namespace cleanarena::apps {
namespace {

namespace fs = std::filesystem;

std::string Escape(const std::string& s) {
  std::string out;
  for (char c : s) {
    switch (c) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      default: out += c;
    }
  }
  return out;
}

std::string Base64(const std::string& bytes) {
  static const char* k = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  size_t i = 0;
  for (; i + 2 < bytes.size(); i += 3) {
    const uint32_t v = (uint32_t(uint8_t(bytes[i])) << 16) | (uint32_t(uint8_t(bytes[i + 1])) << 8) | uint8_t(bytes[i + 2]);
    out += k[v >> 18], out += k[(v >> 12) & 63], out += k[(v >> 6) & 63], out += k[v & 63];
  }
  if (i + 1 == bytes.size()) {
    const uint32_t v = uint32_t(uint8_t(bytes[i])) << 16;
    out += k[v >> 18], out += k[(v >> 12) & 63], out += "==";
  } else if (i + 2 == bytes.size()) {
    const uint32_t v = (uint32_t(uint8_t(bytes[i])) << 16) | (uint32_t(uint8_t(bytes[i + 1])) << 8);
    out += k[v >> 18], out += k[(v >> 12) & 63], out += k[(v >> 6) & 63], out += '=';
  }
  return out;
}

std::string Number(const nlohmann::json& v, const char* format, double scale = 1.0) {
  if (!v.is_number()) return "n/a";
  char buf[48];
  std::snprintf(buf, sizeof buf, format, scale * v.get<double>());
  return buf;
}

std::string Matrix(const std::vector<double>& p, int k) {
  std::ostringstream s;
  s << "<table class=\"matrix\">";
  for (int i = 0; i < k; ++i) {
    s << "<tr>";
    for (int j = 0; j < k; ++j) {
      const double v = p[static_cast<size_t>(i * k + j)];
      char buf[32] = "&ndash;";  // NaN: a row no clean met
      if (std::isfinite(v)) std::snprintf(buf, sizeof buf, "%.3f", v);
      const int shade = static_cast<int>(255 - 160 * std::clamp(v, 0.0, 1.0));
      s << "<td style=\"background:rgb(" << shade << "," << shade << ",255)\">" << buf << "</td>";
    }
    s << "</tr>";
  }
  s << "</table>";
  return s.str();
}

// j[key] of a const json that may lack it (nlohmann's const operator[] of a missing key is
// undefined behaviour — it read freed memory on a family's summary): null then.
const nlohmann::json& At(const nlohmann::json& j, const std::string& key) {
  static const nlohmann::json kNull;
  if (!j.is_object()) return kNull;
  const auto it = j.find(key);
  return it == j.end() ? kNull : *it;
}
// j[i] of a const json that may be no array or too short: null then.
const nlohmann::json& Item(const nlohmann::json& j, size_t i) {
  static const nlohmann::json kNull;
  return j.is_array() && i < j.size() ? j[i] : kNull;
}

}  // namespace

std::string WriteHtmlReport(const std::string& out, const nlohmann::json& summary,
                            const std::map<std::string, core::Scenario>& scenarios) {
  const std::string fidelity = summary.value("fidelity", "");
  std::ostringstream h;
  h << "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>cleanarena tournament</title>\n"
       "<style>body{font-family:sans-serif;margin:2em;max-width:1200px}table{border-collapse:collapse;margin:0.5em 0}"
       "td,th{border:1px solid #bbb;padding:3px 8px;text-align:right}th{background:#eee}td.name{text-align:left}"
       ".matrix td{font-family:monospace}.figs img{max-width:380px;margin:4px;border:1px solid #ddd}"
       "video{width:380px;margin:4px;border:1px solid #ddd}.priv{color:#a50}</style></head><body>\n";
  h << "<h1>cleanarena tournament</h1>\n<p>fidelity <b>" << Escape(fidelity) << "</b>, mode <b>" << Escape(summary.value("mode", ""))
    << "</b>. Actions to &le; 5 % dirt: the action limit where never reached; mean, interquartile mean and bootstrap 95 % CI. "
       "<span class=\"priv\">Privileged</span> agents read the simulator's ground truth: a reference, not a competitor.</p>\n";
  for (const auto& [scenario, agents] : summary.at("scenarios").items()) {
    h << "<h2>" << Escape(scenario) << "</h2>\n<table><tr><th>agent</th><th>episodes</th><th>actions to 5 % (mean)</th><th>IQM</th>"
         "<th>95 % CI</th><th>final dirt</th><th>travel [cells]</th><th>stopped clean</th><th>within 5 of clean</th></tr>\n";
    std::vector<std::pair<double, std::string>> order;
    for (const auto& [agent, s] : agents.items()) {
      const auto& a = At(s, "actions_to_5pct");
      order.emplace_back(a.is_object() && At(a, "mean").is_number() ? At(a, "mean").get<double>() : 1e9, agent);
    }
    std::sort(order.begin(), order.end());
    for (const auto& [_, agent] : order) {
      const auto& s = At(agents, agent);
      const auto& a = At(s, "actions_to_5pct");
      const bool priv = s.value("privileged", false);
      h << "<tr><td class=\"name" << (priv ? " priv" : "") << "\">" << Escape(agent) << (priv ? " (privileged)" : "") << "</td><td>"
        << s.value("episodes", 0) << "</td>";
      if (a.is_object()) {
        h << "<td>" << Number(At(a, "mean"), "%.1f") << "</td><td>" << Number(At(a, "iqm"), "%.1f") << "</td><td>[" << Number(Item(At(a, "ci95"), 0), "%.1f")
          << ", " << Number(Item(At(a, "ci95"), 1), "%.1f") << "]</td>";
      } else {
        h << "<td>n/a</td><td>n/a</td><td>n/a</td>";
      }
      const auto mean = [&](const char* key) { return s.contains(key) && At(s, key).is_object() ? At(At(s, key), "mean") : nlohmann::json(); };
      h << "<td>" << Number(mean("final_dirt_fraction"), "%.1f %%", 100) << "</td><td>" << Number(mean("travel_cells"), "%.1f")
        << "</td><td>" << Number(s.value("stopped_clean_share", nlohmann::json()), "%.0f %%", 100) << "</td><td>"
        << Number(s.value("stopped_within_5_of_clean_share", nlohmann::json()), "%.0f %%", 100) << "</td></tr>\n";
    }
    h << "</table>\n<div class=\"figs\">";
    for (const char* fig : {"fig7_dirt_", "fig6_matrix_", "fig4b_path_"}) {
      const fs::path png = fs::path(out) / (std::string(fig) + scenario + ".png");
      if (!fs::exists(png)) continue;
      std::ifstream in(png, std::ios::binary);
      const std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
      h << "<img alt=\"" << Escape(png.filename().string()) << "\" src=\"data:image/png;base64," << Base64(bytes) << "\">";
    }
    h << "</div>\n";
    // the learned matrices beside the true one
    const auto found = scenarios.find(scenario);
    const int k = found != scenarios.end() ? found->second.mdp().num_classes() : 0;
    std::string matrices, measured;
    for (const auto& [_, agent] : order) {
      const auto& a = At(agents, agent);
      const auto& m = At(a, "mean_learned_transition");
      if (!m.is_array() || static_cast<int>(m.size()) != k * k || k == 0) continue;
      matrices += "<td class=\"name\"><b>" + Escape(agent) + "</b> (learned, mean)" + Matrix(m.get<std::vector<double>>(), k);
      if (a.contains("transition_error") && At(a, "transition_error").is_object()) {
        const auto& e = At(a, "transition_error");
        matrices += "mean |learned &minus; true| " + Number(At(e, "mean"), "%.3f") + " [" + Number(Item(At(e, "ci95"), 0), "%.3f") + ", " +
                    Number(Item(At(e, "ci95"), 1), "%.3f") + "]";
      }
      // the net removal the learner plans with, against the simulator's (noise does not flip it)
      if (a.contains("removal_error") && At(a, "removal_error").is_object() && a.contains("mean_learned_removal")) {
        const auto& e = At(a, "removal_error");
        std::string rho;
        for (const auto& x : At(a, "mean_learned_removal")) rho += (rho.empty() ? "" : " / ") + Number(x, "%.3f");
        matrices += "<br>net removal per class " + rho;
        if (a.contains("true_removal")) {
          std::string t;
          for (const auto& x : At(a, "true_removal")) t += (t.empty() ? "" : " / ") + (x.is_number() ? Number(x, "%.3f") : std::string("n/a"));
          matrices += " (true " + t + ")";
        }
        matrices += ", mean |learned &minus; true| " + Number(At(e, "mean"), "%.3f") + " [" + Number(Item(At(e, "ci95"), 0), "%.3f") + ", " +
                    Number(Item(At(e, "ci95"), 1), "%.3f") + "]";
      }
      matrices += "</td>";
      // the true matrix as measured over this agent's cleans (the first agent's is shown)
      if (measured.empty() && a.contains("true_transition") && At(a, "true_transition").size() == m.size()) {
        std::vector<double> t;
        for (const auto& x : At(a, "true_transition")) t.push_back(x.is_number() ? x.get<double>() : std::nan(""));
        measured = Matrix(t, k) + "measured from the simulator's labels over " + Escape(agent) + "'s cleans";
      }
    }
    if (!matrices.empty()) {
      std::string truth = "<td class=\"name\"><b>true</b> (the simulator's)<br>";
      if (!measured.empty()) {
        truth += measured;
      } else if (fidelity == "grid" && found != scenarios.end()) {
        truth += Matrix(core::TrueTransition(found->second), k) + "configured (grid_fidelity.true_transition)";
      } else {
        truth += "not measured (no ground truth)";
      }
      h << "<h3>P(j | i): learned and true</h3><table><tr>" << truth << "</td>" << matrices << "</tr></table>\n";
    }
    // videos of each agent's first seed
    std::string videos;
    if (fs::is_directory(fs::path(out) / "videos")) {
      for (const auto& [_, agent] : order) {
        for (const auto& e : fs::directory_iterator(fs::path(out) / "videos")) {
          const std::string name = e.path().filename().string();
          if (e.path().extension() == ".mp4" && name.rfind(scenario + "__" + agent + "__", 0) == 0) {
            videos += "<figure style=\"display:inline-block\"><video controls muted preload=\"metadata\" src=\"videos/" + Escape(name) +
                      "\"></video><figcaption>" + Escape(agent) + "</figcaption></figure>";
          }
        }
      }
    }
    if (!videos.empty()) h << "<h3>Videos (first seed)</h3>\n<div>" << videos << "</div>\n";
  }
  // a line the page fills in once its media have loaded (what a headless browser checks)
  h << "<p id=\"media\" style=\"color:#888\">media: loading</p>\n<script>\n"
       "function check(){const i=[...document.images],v=[...document.querySelectorAll('video')];"
       "const ok=i.filter(x=>x.complete&&x.naturalWidth>0).length,ov=v.filter(x=>x.readyState>=1&&x.videoWidth>0).length;"
       "document.getElementById('media').textContent='media: images '+ok+'/'+i.length+', videos '+ov+'/'+v.length;}\n"
       "window.addEventListener('load',()=>{check();document.querySelectorAll('video').forEach(x=>x.addEventListener('loadedmetadata',check));"
       "setTimeout(check,1500);});\n</script>\n</body></html>\n";
  const std::string path = out + "/report.html";
  core::WriteFileAtomically(path, h.str());
  return path;
}

}  // namespace cleanarena::apps
