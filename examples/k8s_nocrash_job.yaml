# NoCrash for one driver as a Kubernetes Indexed Job: 8 pods, each one
# shard (JOB_COMPLETION_INDEX of SAMDRIVE_SHARDS), writing into a shared
# volume's results/ directory, each into its own episodes.shard-I-of-8.jsonl.
# The image is one with this repository built (target/release/bench) at
# /samdrive; `bench report /results` gives the tables once all pods are done.
apiVersion: batch/v1
kind: Job
metadata:
  name: samdrive-nocrash
spec:
  completions: 8
  parallelism: 8
  completionMode: Indexed
  template:
    spec:
      restartPolicy: OnFailure
      containers:
        - name: bench
          image: samdrive:latest
          workingDir: /samdrive
          command: ["target/release/bench", "nocrash", "--driver", "squeeze",
                    "--shard", "env", "--workers", "2",
                    "--results", "/results", "--videos", "none"]
          env:
            - name: SAMDRIVE_SHARDS
              value: "8"
          resources:
            requests: {cpu: "2"}
          volumeMounts:
            - {name: results, mountPath: /results}
      volumes:
        - name: results
          persistentVolumeClaim: {claimName: samdrive-results}
