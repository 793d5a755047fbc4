"""iqv-campaign: expand, run and report campaigns (many runs over grid and random factors).

    iqv-campaign expand CAMPAIGN --index I        # run I as a scenario YAML (iqv-offline reproduces it)
    iqv-campaign list CAMPAIGN                    # how many runs, cells and factor columns
    iqv-campaign run CAMPAIGN [--out DIR] [--workers N [--processes] | --scheduler tcp://HOST:PORT]
                              [--resume] [--keep-series K] [--report REPORT_DIR [--html [--link-images]]]
    iqv-campaign report DIR [--html [--link-images]] [--out REPORT_DIR] [--factor-plots N]

Exit status: 0 on success, 2 on a bad campaign file or option (the message
names the field). See docs/campaigns.md.
"""

from __future__ import annotations

import argparse
import signal
import sys
from pathlib import Path

from iqv_metrics.campaigns.spec import Campaign, cell_label, load_campaign
from iqv_metrics.evaluation.cli_options import add_cluster_options, check_cluster_options, exit_code

LINK_HELP = (
    "with --html: report.html refers to the PNG files beside it instead of embedding them "
    "(no second copy of the images; how docs/campaigns holds them)"
)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="iqv-campaign", description="Robustness campaigns: many offline runs, on Dask.")
    sub = p.add_subparsers(dest="command", required=True)

    e = sub.add_parser("expand", help="print run I of a campaign as a scenario YAML")
    e.add_argument("campaign", help="campaign YAML (a path, or a name in config/campaigns)")
    e.add_argument("--index", type=int, required=True, help="run index, 0 <= I < runs")

    ls = sub.add_parser("list", help="print the campaign's size, cells and columns")
    ls.add_argument("campaign")

    r = sub.add_parser("run", help="run a campaign into DIR (Parquet)")
    r.add_argument("campaign")
    r.add_argument("--out", help="output directory (default out/campaigns/<name>)")
    add_cluster_options(
        r,
        "local workers: threads of this process when every run goes through the batch kernel, else the "
        "worker processes of a Dask LocalCluster (0: in this process, one batch on every core); default: cores",
    )
    r.add_argument(
        "--processes",
        action="store_true",
        help="the local workers as the processes of a Dask LocalCluster even when every run goes through the "
        "batch kernel (by default they are then threads of this process: no worker start-up, one copy of the kernel)",
    )
    r.add_argument("--resume", action="store_true", help="finish an interrupted campaign in DIR")
    r.add_argument(
        "--keep-series",
        type=int,
        default=0,
        metavar="K",
        help="keep the time series of K runs (the worst by RMS and a random sample)",
    )
    r.add_argument("--report", metavar="REPORT_DIR", help="when done, write the report there (as iqv-campaign report)")
    r.add_argument("--html", action="store_true", help="with --report: also a self-contained report.html")
    r.add_argument("--link-images", action="store_true", help=LINK_HELP)

    rep = sub.add_parser("report", help="Markdown (and HTML) report of a campaign directory")
    rep.add_argument("dir")
    rep.add_argument("--html", action="store_true", help="also write a self-contained report.html")
    rep.add_argument("--link-images", action="store_true", help=LINK_HELP)
    rep.add_argument("--out", help="where to write the report (default DIR/report)")
    rep.add_argument(
        "--factor-plots",
        type=int,
        default=6,
        metavar="N",
        help="plot the N random factors most correlated with RMS ||e|| or divergence (default 6)",
    )
    return p


def interrupted_line(campaign: Campaign, out: Path, args: argparse.Namespace) -> str:
    """What a Ctrl-C left: the runs kept on disk and the command that finishes the campaign."""
    from iqv_metrics.campaigns.run import read_parts

    try:
        kept = read_parts(out)
        n = kept.num_rows if kept is not None else 0
    except Exception:  # a part being renamed as the signal came: the count is only informative
        n = -1
    where = "" if args.scheduler is None else f" --scheduler {args.scheduler}"
    workers = "" if args.scheduler is not None else f" --workers {args.workers}"
    workers += " --processes" if getattr(args, "processes", False) and args.scheduler is None else ""
    count = f"{n} of {campaign.total} runs" if n >= 0 else "the finished runs"
    return (
        f"iqv-campaign: interrupted: {count} kept in {out / 'parts'}; finish with: "
        f"iqv-campaign run {args.campaign} --out {out}{workers}{where} --resume"
    )


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    # a shell starting this in the background hands SIGINT over ignored: take Ctrl-C (and SIGINT) back
    signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        if args.command == "report":
            from iqv_metrics.campaigns.report import write_report

            if args.link_images and not args.html:
                raise ValueError("--link-images: only with --html")
            paths = write_report(
                Path(args.dir),
                Path(args.out) if args.out else None,
                html=args.html,
                max_random_plots=args.factor_plots,
                link_images=args.link_images,
            )
            for path in paths:
                print(path)
            return 0
        campaign = load_campaign(args.campaign)
        if args.command == "expand":
            sys.stdout.write(campaign.scenario_yaml(args.index))
            return 0
        if args.command == "list":
            print(
                f"{campaign.name}: {campaign.total} runs = {campaign.cells} cells x {campaign.runs} runs"
                f" (seed {campaign.seed}, paired over: {', '.join(campaign.paired) or 'none'})"
            )
            for cell in range(campaign.cells):
                first, last = cell * campaign.runs, (cell + 1) * campaign.runs - 1
                print(f"  cell {cell}: runs {first}..{last}: {cell_label(campaign, cell)}")
            print("factor columns: " + ", ".join(campaign.factor_columns()))
            return 0
        if args.link_images and not args.html:
            raise ValueError("--link-images: only with --html")
        check_cluster_options(args)
        if args.keep_series < 0:
            raise ValueError(f"--keep-series: expected >= 0, got {args.keep_series}")
        from iqv_metrics.campaigns.run import run_campaign

        out = Path(args.out) if args.out else Path("out") / "campaigns" / campaign.name
        try:
            summary = run_campaign(
                campaign,
                out,
                workers=args.workers,
                scheduler=args.scheduler,
                resume=args.resume,
                keep_series=args.keep_series,
                processes=args.processes,
            )
        except KeyboardInterrupt:
            print(interrupted_line(campaign, out, args), file=sys.stderr)
            return 130
    except ValueError as exc:
        print(f"iqv-campaign: error: {exc}", file=sys.stderr)
        return 2
    for line in summary.lines():
        print(line)
    if args.report:
        from iqv_metrics.campaigns.report import write_report

        for path in write_report(out, Path(args.report), html=args.html, link_images=args.link_images):
            print(path)
    return 0


def command() -> int:
    """The iqv-campaign program (its entry point): main() on the command line, then a quick exit."""
    return exit_code(main())


if __name__ == "__main__":
    sys.exit(command())
