#!/usr/bin/env bash
# chromium_check.sh REPORT_HTML load|video [INDEX]
#
# Opens a kneebench report from file:// in headless Chromium, without
# network, and checks it:
#   load      the page loads with no console message, no failed resource
#             (stylesheet, image) and every image decoded;
#   video N   video number N (0-based, one video per check: many videos
#             playing on one page can stall) plays: currentTime > 0 and no
#             error.
# The page is checked through a copy (.kb-check-*.html, next to the report so
# relative paths resolve) with a small script injected at the top of <head>;
# the report itself has no scripts. The result comes back in document.title
# (--dump-dom after a virtual time budget).
#
# Exit codes: 0 pass, 1 fail, 77 skipped because chromium is not installed
# (ctest SKIP_RETURN_CODE), 2 usage.
set -u

if [ $# -lt 2 ]; then
  echo "usage: $0 REPORT_HTML load|video [INDEX]" >&2
  exit 2
fi
report=$1
mode=$2
index=${3:-0}

browser=""
for b in chromium chromium-browser; do
  if command -v "$b" >/dev/null 2>&1; then browser=$b; break; fi
done
if [ -z "$browser" ]; then
  echo "SKIP: chromium is not installed (apt-get install chromium); the headless browser check did not run"
  exit 77
fi
if [ ! -f "$report" ]; then
  echo "FAIL: $report does not exist" >&2
  exit 1
fi

dir=$(cd "$(dirname "$report")" && pwd)
copy="$dir/.kb-check-$mode-$index-$$.html"
profile=$(mktemp -d)
trap 'rm -rf "$profile" "$copy"' EXIT

case "$mode" in
load)
  probe='<script>(function(){var errs=[];
window.addEventListener("error",function(e){var t=e.target;
 errs.push(t&&(t.src||t.href)?"failed to load "+(t.src||t.href):"script error "+e.message);},true);
window.addEventListener("load",function(){
 var im=document.images;
 for(var i=0;i<im.length;i++){if(!im[i].complete||im[i].naturalWidth===0)errs.push("image not decoded: "+im[i].src);}
 if(document.styleSheets.length<1)errs.push("no stylesheet");
 document.title=errs.length?"KB-FAIL "+errs.join(" | "):"KB-OK images="+im.length+" videos="+document.querySelectorAll("video").length;});
})();</script>'
  ;;
video)
  probe='<script>(function(){
window.addEventListener("load",function(){
 var vs=document.querySelectorAll("video"),v=vs['"$index"'];
 if(!v){document.title="KB-FAIL no video '"$index"' (the page has "+vs.length+")";return;}
 v.muted=true;v.preload="auto";
 v.addEventListener("error",function(){document.title="KB-FAIL video error "+(v.error?v.error.code+" "+v.error.message:"")+" "+v.currentSrc;});
 v.addEventListener("timeupdate",function(){if(v.currentTime>0&&!v.error)document.title="KB-OK video '"$index"' "+v.currentSrc+" currentTime="+v.currentTime;});
 var p=v.play();if(p&&p.catch)p.catch(function(e){document.title="KB-FAIL play(): "+e;});});
})();</script>'
  ;;
*)
  echo "usage: $0 REPORT_HTML load|video [INDEX]" >&2
  exit 2
  ;;
esac

# inject the probe right after <head> (before the stylesheet link)
awk -v probe="$probe" '{print} /<head>/ && !done {print probe; done=1}' "$report" > "$copy"

log="$profile/stderr.txt"
# One page load with a virtual time budget (ms). A loaded machine can run out
# of budget before the first video frame decodes: that gives no verdict at
# all (neither KB-OK nor KB-FAIL), and only then is the check repeated once
# with a larger budget. A KB-FAIL is never retried.
load_page() {
  rm -rf "$profile/user"
  dom=$(timeout 120 "$browser" --headless --no-sandbox --disable-gpu --disable-background-networking \
    --disable-component-update --disable-sync --no-first-run --user-data-dir="$profile/user" \
    --autoplay-policy=no-user-gesture-required --enable-logging=stderr --v=0 \
    --virtual-time-budget="$1" --dump-dom "file://$copy" 2>"$log")
  rc=$?
  title=$(printf '%s' "$dom" | sed -n 's:.*<title>\(.*\)</title>.*:\1:p' | head -1)
}
load_page 15000
case "$title" in
KB-OK*|KB-FAIL*) ;;
*) echo "no verdict within the first time budget (a loaded machine?): retrying once with more time"
   load_page 45000 ;;
esac
console=$(grep -a 'CONSOLE' "$log" || true)

if [ $rc -ne 0 ]; then
  echo "FAIL: chromium exited with $rc"; tail -20 "$log"; exit 1
fi
if [ -n "$console" ]; then
  echo "FAIL: console messages while loading $report:"; echo "$console"; exit 1
fi
case "$title" in
KB-OK*) echo "PASS: $mode $index: ${title#KB-OK }"; exit 0 ;;
KB-FAIL*) echo "FAIL: $mode $index: ${title#KB-FAIL }"; exit 1 ;;
*) echo "FAIL: $mode $index: no verdict from the page (title '$title')"; tail -20 "$log"; exit 1 ;;
esac
