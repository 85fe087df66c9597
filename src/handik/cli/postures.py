"""``handik postures``: inspect posture databases and build the PCA anchor model.

A thin layer over :mod:`handik.synergy.postures` (reading) and :mod:`handik.synergy.pca`
(spectra, reconstruction errors, the model file). Heavy modules are imported inside commands.
"""

from __future__ import annotations

import click

from handik.hand.layout import N_POSTURE

_FORMATS = ("auto", "text26", "csv", "bvh", "glove")


def _reader_options(function):
    """The options every command that reads a posture database shares."""
    options = [
        click.argument("file"),
        click.option("--format", "format_", type=click.Choice(_FORMATS), default="auto", show_default=True,
                     help="File format; auto picks by extension (.bvh, .mat = glove, .csv, else text26)."),
        click.option("--clip", is_flag=True, help="Clip angles into the default hand's joint limits."),
        click.option("--units", type=click.Choice(("rad", "deg")), default="rad", show_default=True,
                     help="Angle units of csv and glove files (and text26)."),
        click.option("--flexion-sign", type=float, default=-1.0, show_default=True,
                     help="text26: factor on the flexion columns (the common files store flexion negative)."),
        click.option("--abduction-sign", type=float, default=1.0, show_default=True,
                     help="text26: factor on the abduction columns."),
        click.option("--column-map", default=None,
                     help="glove: NAME=COLUMN[:GAIN[:OFFSET]],... (0-based column or header name)."),
        click.option("--variable", default=None, help="glove .mat: the variable holding the matrix."),
        click.option("--handedness", type=click.Choice(("right", "left")), default="right", show_default=True,
                     help="bvh: which hand the skeleton is."),
        click.option("--rest-frame", type=int, default=None, help="bvh: frame (0-based) that is the flat hand."),
    ]  # fmt: skip
    for option in reversed(options):
        function = option(function)
    return function


def parse_column_map(text: str) -> dict[str, tuple]:
    """``"a=3,b=x:-1:0.5"`` -> ``{"a": ("3", 1.0, 0.0), "b": ("x", -1.0, 0.5)}``."""
    out = {}
    for item in filter(None, (part.strip() for part in text.split(","))):
        name, sep, spec = item.partition("=")
        fields = spec.split(":")
        try:
            if not sep or not fields[0] or len(fields) > 3:
                raise ValueError
            gain, offset = (float(f) for f in fields[1:] + ["1", "0"][len(fields) - 1 :])
        except ValueError:
            raise click.BadParameter(
                f"expected NAME=COLUMN[:GAIN[:OFFSET]], got {item!r}", param_hint="--column-map"
            ) from None
        out[name.strip()] = (fields[0].strip(), gain, offset)
    if not out:
        raise click.BadParameter("the column map is empty", param_hint="--column-map")
    return out


def _load(file, format_, clip, units, flexion_sign, abduction_sign, column_map, variable, handedness, rest_frame):
    from handik.synergy.postures import load_postures, resolve_format

    fmt = resolve_format(file, format_, glove=column_map is not None)
    options = {
        "default": {},
        "text26": {"flexion_sign": flexion_sign, "abduction_sign": abduction_sign, "units": units},
        "csv": {"units": units},
        "bvh": {"handedness": handedness, "rest_frame": rest_frame},
        "glove": {"variable": variable, "units": units},
    }[fmt]
    if fmt == "glove":
        if column_map is None:
            raise click.UsageError("glove files need --column-map")
        options["column_map"] = parse_column_map(column_map)
    postures = load_postures(file, format_, clip=clip, **options)
    if len(postures) < 2:
        raise ValueError(f"{file}: {len(postures)} posture; PCA needs at least 2")
    return postures


def _describe(postures) -> None:
    from handik.hand.layout import POSTURE_NAMES

    notes = "; ".join(postures.notes)
    click.echo(f"{postures.source}: {len(postures)} postures ({postures.format}{': ' + notes if notes else ''})")
    if postures.n_outside:
        worst = sorted(zip(postures.outside_limits.tolist(), POSTURE_NAMES, strict=True), reverse=True)[:3]
        what = "clipped into them" if postures.clipped else "not clipped; --clip clips them"
        click.echo(
            f"  {postures.n_outside} of {postures.postures.size} angle values lay outside the default hand's joint "
            f"limits ({what}); most in {', '.join(f'{name} ({n})' for n, name in worst if n)}"
        )


@click.group()
def postures() -> None:
    """Posture databases and the PCA synergy model (paper section 4).

    FILE is a posture file or the word 'default' for the built-in generated corpus.
    """


@postures.command()
@_reader_options
@click.option("--max-components", default=6, show_default=True, type=click.IntRange(1, N_POSTURE),
              help="Rows of the spectrum table.")  # fmt: skip
def info(file, format_, clip, units, flexion_sign, abduction_sign, column_map, variable, handedness, rest_frame,
         max_components) -> None:  # fmt: skip
    """Print FILE's PCA spectrum and reconstruction errors beside the default corpus's."""
    from handik.synergy.corpus import default_postures
    from handik.synergy.pca import compare_spectra

    data = _load(file, format_, clip, units, flexion_sign, abduction_sign, column_map, variable, handedness,
                 rest_frame)  # fmt: skip
    _describe(data)
    is_default = data.format == "default"
    result = compare_spectra(
        data.postures, None if is_default else default_postures(), max_components, 3, data.source, "default"
    )
    ratio = 100.0 * result.model.explained_variance_ratio_
    cumulative = 100.0 * result.model.cumulative_variance_ratio_
    if is_default:
        click.echo(f"{'':4}{'variance %':>12}{'cumulative %':>14}   reconstruction error deg")
        click.echo(f"{'l':>4}{'':12}{'':14}{'mean':>9}{'rms':>8}{'max':>8}")
    else:
        ref_ratio = 100.0 * result.reference.explained_variance_ratio_
        ref_cumulative = 100.0 * result.reference.cumulative_variance_ratio_
        click.echo(f"{'':4}{'variance %':>18}{'cumulative %':>18}   reconstruction error deg (file)")
        click.echo(f"{'l':>4}{'file':>9}{'default':>9}{'file':>9}{'default':>9}{'mean':>9}{'rms':>8}{'max':>8}")
    for e in result.errors:
        i = e.n_components - 1
        columns = f"{ratio[i]:12.2f}{cumulative[i]:14.2f}"
        if not is_default:
            columns = f"{ratio[i]:9.2f}{ref_ratio[i]:9.2f}{cumulative[i]:9.2f}{ref_cumulative[i]:9.2f}"
        click.echo(f"{e.n_components:4d}{columns}{e.mean_abs_deg:9.2f}{e.rms_deg:8.2f}{e.max_abs_deg:8.1f}")
    if not is_default:
        angles = ", ".join(f"{a:.1f}" for a in result.angles_deg)
        click.echo(f"Principal angles between the top-{result.k} subspaces of the file and the default: {angles} deg")


@postures.command()
@_reader_options
@click.option("--components", "-l", required=True, type=click.IntRange(1, N_POSTURE), help="Anchor dimension l.")
@click.option("--out", required=True, type=click.Path(dir_okay=False), help="Model file to write (.npz).")
def build(file, format_, clip, units, flexion_sign, abduction_sign, column_map, variable, handedness, rest_frame,
          components, out) -> None:  # fmt: skip
    """Fit the PCA anchor model to FILE and save it as .npz."""
    from handik.outputs import claim, output_file
    from handik.synergy.pca import SynergyModel, reconstruction_errors

    click.get_current_context().with_resource(claim([output_file("--out", out)], inputs=[file]))
    data = _load(file, format_, clip, units, flexion_sign, abduction_sign, column_map, variable, handedness,
                 rest_frame)  # fmt: skip
    _describe(data)
    model = SynergyModel.fit(data.postures, components, source=data.source)
    model.save(out)
    error = reconstruction_errors(model, data.postures, components)[-1]
    explained = 100 * model.cumulative_variance_ratio_[components - 1]
    click.echo(
        f"Wrote {out}: {components} of 20 components explaining {explained:.2f} % of the variance of "
        f"{len(data)} postures; reconstruction error mean {error.mean_abs_deg:.2f} deg, max {error.max_abs_deg:.1f} deg"
    )
