#!/usr/bin/env bash
# A real single-node Slurm (Debian's slurm-wlm and munge) for the sweep tests:
#   tools/slurm-single-node.sh start   # munged, slurmctld, slurmd; waits until sinfo shows the node idle
#   tools/slurm-single-node.sh stop    # stops the three daemons by their pid files
# Runs as root without systemd; state, spool, logs and pid files under $SLURM_DIR
# (default /tmp/mixrl-slurm). The recipe is the one measured in ../shared/deps.md.
set -euo pipefail
SLURM_DIR=${SLURM_DIR:-/tmp/mixrl-slurm}
HOST=$(hostname -s)

start() {
  mkdir -p /run/munge /var/log/munge /var/lib/munge /etc/munge "$SLURM_DIR"/{state,spool,log}
  if [ ! -s /etc/munge/munge.key ]; then
    dd if=/dev/urandom of=/etc/munge/munge.key bs=1024 count=1 status=none
  fi
  chown -R munge:munge /run/munge /var/log/munge /var/lib/munge /etc/munge
  chmod 700 /var/log/munge /etc/munge
  chmod 400 /etc/munge/munge.key
  if ! pgrep -x munged >/dev/null; then
    runuser -u munge -- /usr/sbin/munged
  fi
  munge -n | unmunge | grep -q 'STATUS: *Success'
  mkdir -p /etc/slurm
  cat > /etc/slurm/slurm.conf <<EOF
ClusterName=mixrl
SlurmctldHost=$HOST
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
ReturnToService=2
StateSaveLocation=$SLURM_DIR/state
SlurmdSpoolDir=$SLURM_DIR/spool
SlurmctldLogFile=$SLURM_DIR/log/slurmctld.log
SlurmdLogFile=$SLURM_DIR/log/slurmd.log
SlurmctldPidFile=$SLURM_DIR/slurmctld.pid
SlurmdPidFile=$SLURM_DIR/slurmd.pid
NodeName=$HOST CPUs=$(nproc) State=UNKNOWN
PartitionName=main Nodes=$HOST Default=YES MaxTime=INFINITE State=UP
EOF
  pgrep -x slurmctld >/dev/null || slurmctld
  pgrep -x slurmd >/dev/null || slurmd
  for _ in $(seq 1 60); do
    if sinfo -h -o '%a %T' 2>/dev/null | grep -q '^up idle'; then
      echo "slurm: node $HOST idle"
      return 0
    fi
    sleep 1
  done
  echo "slurm: the node did not come up; logs in $SLURM_DIR/log" >&2
  sinfo >&2 || true
  return 1
}

stop() {
  for p in "$SLURM_DIR/slurmd.pid" "$SLURM_DIR/slurmctld.pid"; do
    [ -s "$p" ] && kill "$(cat "$p")" 2>/dev/null || true
  done
  pkill -x munged 2>/dev/null || true
}

case "${1:-}" in
  start) start ;;
  stop) stop ;;
  *) echo "usage: $0 start|stop" >&2; exit 2 ;;
esac
