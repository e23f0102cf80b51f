/*
 * SVG cutting sheets (include/lk/export.h, LK_EXPORT_SVG): sheets stacked top to
 * bottom, each with its parts' outlines (red), pin holes as circles (blue) and a label
 * per part, then the layer/part list. Lengths in the file's units; y grows downward.
 */
#include <math.h>
#include <string.h>

#include "io/export_internal.h"

/* XML text: escape markup characters, replace control characters. */
static void xml_text(struct lk__obuf *b, const char *s)
{
    for (; *s; s++) {
        unsigned char c = (unsigned char)*s;
        if (c == '<')
            lk__ob_printf(b, "&lt;");
        else if (c == '>')
            lk__ob_printf(b, "&gt;");
        else if (c == '&')
            lk__ob_printf(b, "&amp;");
        else if (c == '"')
            lk__ob_printf(b, "&quot;");
        else if (c < 0x20)
            lk__ob_printf(b, "?");
        else
            lk__ob_bytes(b, s, 1);
    }
}

void lk__export_svg(const struct lk__export_job *j, struct lk__obuf *b)
{
    double sep = LK__EXPORT_SHEET_SEP, line = 6;
    double list_h = line * (j->n_layers + 3);
    double total_h = j->sheets * j->H + (j->sheets - 1) * sep + sep + list_h;
    const char *units = j->a->units ? j->a->units : "mm";
    int mm = strcmp(units, "mm") == 0 || strcmp(units, "cm") == 0 || strcmp(units, "in") == 0;
    lk__ob_printf(b, "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    lk__ob_printf(b,
                  "<svg xmlns=\"http://www.w3.org/2000/svg\" version=\"1.1\" width=\"%.3f%s\" "
                  "height=\"%.3f%s\" viewBox=\"0 0 %.3f %.3f\">\n",
                  j->W, mm ? units : "", total_h, mm ? units : "", j->W, total_h);
    lk__ob_printf(b, "<title>");
    xml_text(b, j->a->name ? j->a->name : "linkage");
    lk__ob_printf(b, " parts</title>\n<style>.sheet{fill:none;stroke:#999;stroke-width:0.3}"
                     ".cut{fill:none;stroke:#d00;stroke-width:0.2}"
                     ".hole{fill:none;stroke:#00d;stroke-width:0.2}"
                     ".label{font-family:sans-serif;fill:#000}</style>\n");
    for (int s = 0; s < j->sheets; s++) {
        double top = s * (j->H + sep);
        lk__ob_printf(b,
                      "<g id=\"sheet-%d\">\n<rect class=\"sheet\" x=\"0\" y=\"%.4f\" "
                      "width=\"%.4f\" height=\"%.4f\"/>\n",
                      s + 1, top, j->W, j->H);
        for (int i = 0; i < j->n; i++) {
            if (j->place[i].sheet != s)
                continue;
            const struct lk_fab_shape *sh = &j->placed[i];
            lk__ob_printf(b, "<g class=\"part\" id=\"part-");
            xml_text(b, lk__export_part_id(j, i));
            lk__ob_printf(
                b, "\" data-layer=\"%d\">\n<path class=\"cut\" fill-rule=\"evenodd\" d=\"",
                j->layer[i]);
            for (int l = 0; l < sh->n_loops; l++) {
                if (sh->loops[l].pin >= 0)
                    continue;
                for (int k = 0; k < sh->loops[l].n; k++)
                    lk__ob_printf(b, "%s%.4f %.4f", k ? " L" : "M", sh->loops[l].pts[2 * k],
                                  top + j->H - sh->loops[l].pts[2 * k + 1]);
                lk__ob_printf(b, " Z ");
            }
            lk__ob_printf(b, "\"/>\n");
            for (int l = 0; l < sh->n_loops; l++) {
                if (sh->loops[l].pin < 0)
                    continue;
                double cx, cy, r;
                lk__export_hole_circle(&sh->loops[l], &cx, &cy, &r);
                lk__ob_printf(b,
                              "<circle class=\"hole\" cx=\"%.4f\" cy=\"%.4f\" r=\"%.4f\" "
                              "data-pin=\"",
                              cx, top + j->H - cy, 0.5 * j->hole);
                xml_text(b, j->a->pins[sh->loops[l].pin].id);
                lk__ob_printf(b, "\"/>\n");
            }
            double fs = fmin(0.8 * j->f->bar_width, 0.3 * (sh->bbox[3] - sh->bbox[1]));
            lk__ob_printf(b,
                          "<text class=\"label\" x=\"%.4f\" y=\"%.4f\" font-size=\"%.3f\" "
                          "text-anchor=\"middle\">",
                          0.5 * (sh->bbox[0] + sh->bbox[2]),
                          top + j->H - 0.5 * (sh->bbox[1] + sh->bbox[3]) + 0.35 * fs, fs);
            xml_text(b, lk__export_part_id(j, i));
            lk__ob_printf(b, " L%d</text>\n</g>\n", j->layer[i]);
        }
        lk__ob_printf(b, "</g>\n");
    }
    double y = j->sheets * (j->H + sep);
    lk__ob_printf(b, "<g id=\"parts-list\" class=\"label\" font-size=\"%.2f\">\n", 0.8 * line);
    lk__ob_printf(b, "<text x=\"2\" y=\"%.3f\">", y + line);
    lk__export_summary(j, b);
    lk__ob_printf(b, "</text>\n");
    for (int L = 0; L < j->n_layers; L++) {
        lk__ob_printf(b, "<text x=\"2\" y=\"%.3f\">layer %d:", y + line * (L + 2), L);
        for (int i = 0; i < j->n; i++)
            if (j->layer[i] == L) {
                lk__ob_printf(b, " ");
                xml_text(b, lk__export_part_id(j, i));
                lk__ob_printf(b, " (sheet %d)", j->place[i].sheet + 1);
            }
        lk__ob_printf(b, "</text>\n");
    }
    lk__ob_printf(b, "</g>\n</svg>\n");
}
