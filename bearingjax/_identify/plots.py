"""The plots of an identification and of its posterior (matplotlib, imported when drawn)."""

import numpy as np


def plot_identification(result, channel=None, fmax=4000.0):
    """Measured vs fitted spectrum of one channel (the unknowns' lines labelled by family), and
    the loss history of [`bearingjax.IdentificationResult`][] `result`."""
    import matplotlib.pyplot as plt

    ch = channel or next(iter(result.measured.channels))
    fig, ax = plt.subplots(1, 2, figsize=(11, 3.5), gridspec_kw={"width_ratios": [3, 1]})
    f = result.measured.frequencies
    sel = (f > 0) & (f <= fmax)
    meas = np.abs(result.measured.channels[ch])[sel]
    ax[0].semilogy(f[sel], meas, "k", lw=0.8, label="measured")
    if result.fitted is not None:
        ax[0].semilogy(
            f[sel], np.abs(result.fitted.channels[ch])[sel], "C1--", lw=0.8, label="fitted"
        )
    # the unknowns' lines, one colour per component, each labelled with its family
    groups = list(dict.fromkeys(lab.split(":")[0] for _, lab in result.lines))
    top = np.max(meas)
    for fl, lab in result.lines:
        if fl <= fmax:
            c = f"C{2 + groups.index(lab.split(':')[0]) % 8}"
            ax[0].axvline(fl, color=c, lw=0.6, alpha=0.6, ls=":")
            ax[0].text(
                fl,
                top * 1.5,
                lab.split(": ")[-1],
                rotation=90,
                fontsize=6,
                va="bottom",
                ha="center",
                color=c,
            )
    for i, g in enumerate(groups):
        ax[0].plot([], [], color=f"C{2 + i % 8}", ls=":", label=g)
    if result.lines:
        ax[0].set_ylim(top=top * 3e3)  # room for the labels
    ax[0].set(xlabel="frequency (Hz)", ylabel=f"|{ch}|", title=f"channel {ch}")
    ax[0].legend(fontsize=7, loc="lower left")
    ax[1].semilogy(result.loss_history)
    ax[1].set(xlabel="iteration", ylabel="loss")
    for a in ax:
        a.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def plot_posterior(post, level=0.95):
    """Per parameter of [`bearingjax.Posterior`][] `post`: the histogram of its draws and its
    interval, beside the Gauss-Newton normal density and interval."""
    import matplotlib.pyplot as plt

    from .posterior import unit_of

    p = len(post.names)
    fig, axes = plt.subplots(1, p, figsize=(3.6 * p, 3.0), squeeze=False)
    iv, gn = post.interval(level), post.fit_interval(level)
    x = post.pooled()
    for i, ax in enumerate(axes[0]):
        f, unit = unit_of(post.kinds[i])
        ax.hist(x[:, i] * f, bins=40, density=True, color="C0", alpha=0.5, label="NUTS")
        m, s = post.fit_values[i] * f, post.fit_standard_errors[i] * f
        if np.isfinite(s) and s > 0:
            g = np.linspace(m - 4 * s, m + 4 * s, 200)
            ax.plot(
                g,
                np.exp(-0.5 * ((g - m) / s) ** 2) / (s * np.sqrt(2 * np.pi)),
                "C1",
                label="Gauss-Newton",
            )
        for a, b, c in ((iv[i, 0], iv[i, 1], "C0"), (gn[i, 0], gn[i, 1], "C1")):
            ax.axvline(a * f, color=c, ls=":", lw=1)
            ax.axvline(b * f, color=c, ls=":", lw=1)
        ax.set(xlabel=post.names[i] + (f" ({unit})" if unit else ""), yticks=[])
        ax.grid(alpha=0.3)
    axes[0][0].legend(fontsize=7)
    fig.tight_layout()
    return fig
